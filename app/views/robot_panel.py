"""Robot panel: the last decoded gesture instruction shown as the command a robot would execute,
plus the live FSM state (viser; one per client).

`build(client, services, player)` adds the panel to the current GUI container and returns a
`RobotPanel`; call `panel.update(frame_outputs)` with each processed frame's outputs (the player
or a stream loop does this — it reads `fsm_state` / `instruction` / `tokens` when present, so any
pipeline containing the `gesture-fsm` stage drives it). Rendering is the pure `describe_*`
functions below (tested without a browser).
"""

from __future__ import annotations

import threading
from typing import Any

_TASK_VERBS = {
    "HOVER": "hover in place",
    "FOLLOW": "follow the diver",
    "LEFT": "swim left",
    "RIGHT": "swim right",
    "UP": "ascend",
    "DOWN": "descend",
    "SNAP": "take snapshots",
    "EXEC": "execute program",
}


def describe_action(a: dict[str, Any]) -> str:
    """One robot command line for an action dict of a decoded instruction."""
    task = a.get("task")
    if task == "PARAM":
        what = f"parameter #{a.get('param')}" + (f" ({a['name']})" if a.get("name") else "")
        op = a.get("op")
        if op == "DEFAULT":
            return f"reset {what} to its default"
        steps = a.get("steps", 1)
        return f"{'increase' if op == 'INCREASE' else 'decrease'} {what} by {steps} step{'s' if steps != 1 else ''}"
    if task == "MENU":
        return f"select menu {a.get('menu')}" + (f" ({a['name']})" if a.get("name") else "")
    if task == "EXEC":
        name = a.get("program_name")
        return f"execute program #{a.get('program')}" + (f" ({name})" if name else "")
    verb = _TASK_VERBS.get(str(task), str(task).lower())
    dur = a.get("duration_s")
    return verb + (f" for {dur} s" if dur else " until further notice")


def describe_instruction(ins: dict[str, Any] | None) -> str:
    """Markdown for the last instruction: mode, commands, gesture text and frame span."""
    if not ins:
        return "_No instruction decoded yet._"
    mode = ins.get("mode")
    head = {
        "STOP": "**STOP** the current program, then:",
        "CONTD": "**CONTINUE** the current program and:",
        "MENU": "**MENU**:",
    }.get(str(mode), f"**{mode}**")
    lines = [head] + [f"{i + 1}. {describe_action(a)}" for i, a in enumerate(ins.get("actions", []))]
    span = f"frames {ins.get('start_frame')}–{ins.get('end_frame')}"
    if ins.get("start_s") is not None and ins.get("end_s") is not None:
        span += f" ({ins['start_s']:.1f}–{ins['end_s']:.1f} s)"
    lines.append(f"\n`{ins.get('text', '')}` · {span}")
    return "\n".join(lines)


def describe_state(state: dict[str, Any] | None, tokens: dict[str, Any] | None = None) -> str:
    if not state:
        return "FSM: _not running_ (choose the `gestures` pipeline)"
    cand = state.get("candidate") or {}
    pair = cand.get("pair")
    hold = f"{cand.get('count', 0)}/{cand.get('needed', '?')}" if pair else "–"
    txt = f"FSM **{state.get('state')}**"
    if state.get("partial"):
        txt += f" · so far `{state['partial']}`"
    txt += f" · pair {pair} held {hold}"
    if tokens:
        conf = [f"{s['token']} {s['confidence']:.2f}" if s else "–" for s in (tokens.get("left"), tokens.get("right"))]
        txt += f" · L {conf[0]} / R {conf[1]}"
    return txt


class RobotPanel:
    def __init__(self, client, services, player) -> None:
        self.client, self.svc, self.player = client, services, player
        gui = client.gui
        self._lock = threading.Lock()
        self.last: dict[str, Any] | None = None
        with gui.add_folder("Robot", expand_by_default=True):
            self.gui_command = gui.add_markdown(describe_instruction(None))
            self.gui_state = gui.add_markdown(describe_state(None))
            self.gui_count = gui.add_number("Instructions decoded", initial_value=0, disabled=True)
            self.gui_clear = gui.add_button("Clear", icon="trash")

        @self.gui_clear.on_click
        def _(_e) -> None:
            self.clear()

    def update(self, outputs: dict[str, Any]) -> None:
        """Feed one processed frame's outputs (no-op when the pipeline has no gesture decoder)."""
        state = outputs.get("fsm_state")
        if not isinstance(state, dict):
            return
        with self._lock:
            ins = outputs.get("instruction")
            if isinstance(ins, dict):
                self.last = ins
                self.gui_command.content = describe_instruction(ins)
            so_far = outputs.get("instructions_so_far")
            if isinstance(so_far, list):
                self.gui_count.value = len(so_far)
            self.gui_state.content = describe_state(state, outputs.get("tokens"))

    def clear(self) -> None:
        with self._lock:
            self.last = None
            self.gui_command.content = describe_instruction(None)
            self.gui_count.value = 0

    def reset(self) -> None:
        """The player's pipeline or source changed: the FSM state shown belonged to the previous one."""
        self.clear()
        with self._lock:
            self.gui_state.content = describe_state(None)


def build(client, services, player) -> RobotPanel:
    """Add the Robot panel to `client`'s GUI (inside whatever tab/folder is current)."""
    return RobotPanel(client, services, player)
