"""The viser dashboard: one server in the FastAPI process, per-client views (a reload is a new
client, so every client builds its own panel and player on connect)."""

from __future__ import annotations

import logging
import threading

import viser

from app.views import access
from app.views.jobs_panel import JobsPanel
from app.views.media_browser import MediaBrowser
from app.views.player import Player
from app.views.results_dock import ResultsDock, dock_controls
from app.views.zoom import RoiZoom

log = logging.getLogger(__name__)


class Dashboard:
    def __init__(self, server: viser.ViserServer, services, default_media: str | None) -> None:
        self.server = server
        self.svc = services
        self.default_media = default_media
        self.port = server.get_port()
        self.players: dict[int, Player] = {}
        self.panels: dict[int, JobsPanel] = {}
        self.zooms: dict[int, RoiZoom] = {}
        self.restorations: dict[int, object] = {}
        self.pose_views: dict[int, object] = {}
        self._stop = threading.Event()

        @server.on_client_connect
        def _(client: viser.ClientHandle) -> None:
            # links and the editor iframe use the host the browser connected with, never 0.0.0.0
            api = (
                f"http://{access.public_host(access.client_host(server, client.client_id), services.settings.host)}"
                f":{services.settings.api_port}"
            )
            # picture first: a narrower, collapsible panel docked right; the frame fits the rest
            client.gui.configure_theme(control_width="medium", dark_mode=True)
            dock_controls(client)
            results = ResultsDock(client)
            tabs = client.gui.add_tab_group()
            with tabs.add_tab("Player", icon=viser.IconName("player-play")):
                player = Player(client, self.svc, self.default_media)
                self.zooms[client.client_id] = RoiZoom(client, self.svc, player, results=results)
                from app.views.attention_view import AttentionView

                AttentionView(client, self.svc, player, self.zooms[client.client_id], results=results)
                from app.views.restoration_view import RestorationPanel

                self.restorations[client.client_id] = RestorationPanel(client, self.svc, player, results=results)
                with client.gui.add_folder("Robot (gesture commands)", expand_by_default=False):
                    from app.views import robot_panel

                    panel = robot_panel.build(client, self.svc, player)
                    player.on_result.append(panel.update)
                    player.on_reset.append(panel.reset)
                from app.views import follow_view

                fpanel = follow_view.build(client, self.svc, player)
                player.on_result.append(fpanel.update)
                player.on_reset.append(fpanel.reset)
            with tabs.add_tab("Media", icon=viser.IconName("movie")):
                MediaBrowser(client, self.svc, api, on_change=player.refresh_media)
            with tabs.add_tab("Jobs", icon=viser.IconName("list-check")):
                self.panels[client.client_id] = JobsPanel(client, self.svc, player)
            with tabs.add_tab("Annotate", icon=viser.IconName("brush")):
                from app.views import annotate_view

                annotate_view.build(client, self.svc, api_base=api)
            with tabs.add_tab("Pose 3D", icon=viser.IconName("3d-cube-sphere")):
                from app.views import pose_view

                self.pose_views[client.client_id] = pose_view.build(client, self.svc)
            with tabs.add_tab("Synthetic", icon=viser.IconName("cube")):
                try:
                    from app.views import synthetic

                    synthetic.build(client, client.gui)
                except ImportError as exc:  # the data engine's extras (embreex) are not installed
                    client.gui.add_markdown(f"Synthetic preview unavailable: {exc}")
            self.players[client.client_id] = player

        @server.on_client_disconnect
        def _(client: viser.ClientHandle) -> None:
            p = self.players.pop(client.client_id, None)
            self.panels.pop(client.client_id, None)
            self.zooms.pop(client.client_id, None)
            self.restorations.pop(client.client_id, None)
            self.pose_views.pop(client.client_id, None)
            if p is not None:
                p.close()

        self._ticker = threading.Thread(target=self._tick, name="dashboard-jobs", daemon=True)
        self._ticker.start()
        threading.Thread(target=self._prepare_default_look, name="dashboard-default-look", daemon=True).start()

    def _prepare_default_look(self) -> None:
        """Prepare the default live look's models (backend selection, once per machine) before the
        first browser asks for them, so a first visit rarely waits on 'preparing model'."""
        from app.pipeline import model_prep
        from app.pipeline.live_look import choose

        try:
            look = choose(self.svc.registry, self.svc.pipelines.ids())
            for mid in model_prep.unprepared(self.svc.registry, [look.model] if look else []):
                model_prep.prepare(self.svc.registry, mid)
        except Exception:  # the player prepares (and reports) it on first use instead
            log.debug("default look preparation failed", exc_info=True)

    def _tick(self) -> None:
        while not self._stop.wait(1.0):
            for player in list(self.players.values()):
                try:
                    if player.gui_media.options != tuple(player._source_options()):
                        player.refresh_media()  # new uploads, recordings and streams appear by themselves
                except Exception:
                    log.debug("source refresh failed", exc_info=True)
            for panel in list(self.panels.values()):
                try:
                    panel.refresh()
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
        for p in list(self.players.values()):
            p.close()
        self.server.stop()
