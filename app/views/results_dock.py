"""The dashboard's layout: picture first (in the spirit of Cockpit and Rerun).

The control panel is docked to the right edge at `PANEL_WIDTH` px (viser's dock: the canvas, and
so the player's frame, is fitted to the space the panel leaves, and the panel's « » handle rails
it to a 36 px strip). Result images (zoom crops, enhancer comparisons, SESR outputs, the SUIM
legend) go to a 'Results' dock stacked under the controls in the same column: next to the image,
not below the fold of the control panel. The dock stays hidden until it has something to show.
"""

from __future__ import annotations

#: the docked control panel's width in CSS px (viser's 'large' floating panel was ~370 px and
#: covered the right third of the frame)
PANEL_WIDTH = 300


def dock_controls(client, width: int = PANEL_WIDTH) -> None:
    """Dock the client's control panel to the right edge (collapsible) at `width` px."""
    main = client.gui.main_panel
    main.dock_right()
    main.set_width(width)


class ResultsDock:
    """One client's 'Results' dock. `container()` is a GUI context for result widgets; `show()`
    reveals the dock (views call it when they pin a result)."""

    def __init__(self, client) -> None:
        self.client = client
        self.panel = client.gui.add_panel(visible=False)
        self.tab = self.panel.add_tab("Results", icon="photo")
        self.panel.dock_below(client.gui.main_panel)
        self.shown = False

    def container(self):
        return self.tab

    def show(self) -> None:
        if not self.shown:
            self.shown = True
            self.panel.visible = True


def build(client, width: int = PANEL_WIDTH) -> ResultsDock:
    """Dock the control panel right (`dock_controls`) and add the hidden Results dock under it."""
    dock_controls(client, width)
    return ResultsDock(client)
