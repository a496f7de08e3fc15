"""The viser dashboard: one server in the FastAPI process, per-client views (a reload is a new
client, so every client builds its own panels and player on connect).

Every panel comes from its module's `build(...)` function; `Dashboard._build(client)` composes
them into the tabs and keeps one client's panels, by name, in a `ClientPanels`.
"""

from __future__ import annotations

import logging
import threading
from dataclasses import dataclass
from typing import Any

import viser

from app.views import (
    access,
    annotate_view,
    attention_view,
    follow_view,
    jobs_panel,
    media_browser,
    pose_view,
    restoration_view,
    results_dock,
    robot_panel,
)
from app.views import player as player_view
from app.views import zoom as zoom_view

log = logging.getLogger(__name__)


@dataclass
class ClientPanels:
    """One browser client's panels, each as its `build()` returned it."""

    player: player_view.Player
    results: results_dock.ResultsDock
    zoom: zoom_view.RoiZoom
    attention: attention_view.AttentionView
    restoration: restoration_view.RestorationPanel
    robot: robot_panel.RobotPanel
    follow: follow_view.FollowPanel
    media: media_browser.MediaBrowser
    jobs: jobs_panel.JobsPanel
    annotate: annotate_view.AnnotateView
    pose: pose_view.PoseView
    synthetic: Any = None  # None when the data engine's extras are not installed


def build_synthetic(client) -> Any:
    """The Synthetic tab, or a note when the data engine's extras (embreex) are not installed."""
    try:
        from app.views import synthetic

        return synthetic.build(client, client.gui)
    except ImportError as exc:
        client.gui.add_markdown(f"Synthetic preview unavailable: {exc}")
        return None


class Dashboard:
    def __init__(self, server: viser.ViserServer, services, default_media: str | None) -> None:
        self.server = server
        self.svc = services
        self.default_media = default_media
        self.port = server.get_port()
        self.clients: dict[int, ClientPanels] = {}
        #: each client's player by client id, a live dict (callers hold it while clients come and go)
        self.players: dict[int, player_view.Player] = {}
        self._stop = threading.Event()
        server.on_client_connect(self._connect)
        server.on_client_disconnect(self._disconnect)
        self._ticker = threading.Thread(target=self._tick, name="dashboard-jobs", daemon=True)
        self._ticker.start()
        threading.Thread(target=self._prepare_default_look, name="dashboard-default-look", daemon=True).start()

    def api_base(self, client: viser.ClientHandle) -> str:
        """Links and the editor iframe use the host the browser connected with, never 0.0.0.0."""
        host = access.public_host(access.client_host(self.server, client.client_id), self.svc.settings.host)
        return f"http://{host}:{self.svc.settings.api_port}"

    def _connect(self, client: viser.ClientHandle) -> None:
        panels = self.clients[client.client_id] = self._build(client)
        self.players[client.client_id] = panels.player

    def _build(self, client: viser.ClientHandle) -> ClientPanels:
        """Compose one client's dashboard: picture first (a narrower, collapsible panel docked right;
        the frame fits the rest), then the tabs."""
        svc, api = self.svc, self.api_base(client)
        client.gui.configure_theme(control_width="medium", dark_mode=True)
        results = results_dock.build(client)
        tabs = client.gui.add_tab_group()
        with tabs.add_tab("Player", icon=viser.IconName("player-play")):
            player = player_view.build(client, svc, self.default_media)
            zoom = zoom_view.build(client, svc, player, results=results)
            attention = attention_view.build(client, svc, player, zoom, results=results)
            restoration = restoration_view.build(client, svc, player, results=results)
            with client.gui.add_folder("Robot (gesture commands)", expand_by_default=False):
                robot = robot_panel.build(client, svc, player)
            follow = follow_view.build(client, svc, player)
            for panel in (robot, follow):  # panels that follow the per-frame results
                player.on_result.append(panel.update)
                player.on_reset.append(panel.reset)
        with tabs.add_tab("Media", icon=viser.IconName("movie")):
            media = media_browser.build(client, svc, api, on_change=player.refresh_media)
        with tabs.add_tab("Jobs", icon=viser.IconName("list-check")):
            jobs = jobs_panel.build(client, svc, player)
        with tabs.add_tab("Annotate", icon=viser.IconName("brush")):
            annotate = annotate_view.build(client, svc, api_base=api)
        with tabs.add_tab("Pose 3D", icon=viser.IconName("3d-cube-sphere")):
            pose = pose_view.build(client, svc)
        with tabs.add_tab("Synthetic", icon=viser.IconName("cube")):
            synthetic = build_synthetic(client)
        return ClientPanels(
            player=player,
            results=results,
            zoom=zoom,
            attention=attention,
            restoration=restoration,
            robot=robot,
            follow=follow,
            media=media,
            jobs=jobs,
            annotate=annotate,
            pose=pose,
            synthetic=synthetic,
        )

    def _disconnect(self, client: viser.ClientHandle) -> None:
        panels = self.clients.pop(client.client_id, None)
        self.players.pop(client.client_id, None)
        if panels is not None:
            panels.player.close()

    def _prepare_default_look(self) -> None:
        """Prepare the default live look's models before the first browser asks for them."""
        from app.pipeline.warmup import prepare_default_look

        try:
            prepare_default_look(self.svc.registry, self.svc.pipelines.ids())
        except Exception:  # the player prepares (and reports) it on first use instead
            log.debug("default look preparation failed", exc_info=True)

    def _tick(self) -> None:
        while not self._stop.wait(1.0):
            for panels in list(self.clients.values()):
                try:
                    panels.player.refresh_media_if_changed()  # new uploads, recordings and streams appear by themselves
                except Exception:
                    log.debug("source refresh failed", exc_info=True)
                try:
                    panels.jobs.refresh()
                except Exception:  # a closing client
                    log.debug("job panel refresh failed", exc_info=True)

    @classmethod
    def start(cls, services, host: str, port: int) -> Dashboard:
        default = services.ensure_sample_media()
        policy = access.AccessPolicy.from_settings(services.settings)
        server = access.start_viser(policy, host=host, port=port, label="SeaScope", verbose=False)
        return cls(server, services, default)

    def stop(self) -> None:
        self._stop.set()
        for panels in list(self.clients.values()):
            panels.player.close()
        self.server.stop()
