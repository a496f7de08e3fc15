"""RoboChatGest FSM decoder: the study instructions, flicker, repeats, fuzz, menu, config."""

from __future__ import annotations

import random

import pytest

from app.systems.gestures.fsm import MAPPING, START_TOKENS, GestureDecoder, expand_pairs, token_text
from app.systems.gestures.instructions import InstructionSetError, load_instruction_set
from app.systems.gestures.tokens import TOKENS

STUDY = {  # docs/gestures.md, dissertation §4 user study
    "N1": (
        [("0", "0"), ("5", "5"), ("ok", "5"), ("ok", "0"), ("ok", "ok")],
        "STOP HOVER 5 0 GO",
        "STOP",
        [{"task": "HOVER", "duration_s": 50}],
    ),
    "N2": (
        [("pic", "0"), ("pic", "pic"), ("ok", "2"), ("ok", "0"), ("ok", "ok")],
        "CONTD SNAP 2 0 GO",
        "CONTD",
        [{"task": "SNAP", "duration_s": 20}],
    ),
    "N3": (
        [("pic", "0"), ("3", "pic"), ("left", "pic"), ("ok", "ok")],
        "CONTD PARAM#3 DECREASE GO",
        "CONTD",
        [{"task": "PARAM", "param": 3, "name": "turn_rate", "op": "DECREASE", "steps": 1}],
    ),
    "N4": (
        [("0", "0"), ("pic", "2"), ("ok", "1"), ("ok", "ok")],
        "STOP EXEC 1 GO",
        "STOP",
        [{"task": "EXEC", "program": 1, "program_name": "diver-following"}],
    ),
    "Sa": (
        [("0", "0"), ("pic", "2"), ("ok", "2"), ("pic", "ok"), ("pic", "pic"), ("ok", "ok")],
        "STOP EXEC 2 AND SNAP GO",
        "STOP",
        [{"task": "EXEC", "program": 2, "program_name": "survey-lawnmower"}, {"task": "SNAP", "duration_s": None}],
    ),
    "Sb": (
        [("pic", "0"), ("pic", "pic"), ("ok", "5"), ("ok", "0"), ("pic", "ok"), ("5", "1"), ("ok", "ok")],
        "CONTD SNAP 5 0 AND FOLLOW GO",
        "CONTD",
        [{"task": "SNAP", "duration_s": 50}, {"task": "FOLLOW", "duration_s": None}],
    ),
}


@pytest.mark.parametrize("name", sorted(STUDY))
@pytest.mark.parametrize("n,hold", [(10, 10), (10, 17), (2, 3)])
def test_study_instructions_decode(name, n, hold):
    seq, text, mode, actions = STUDY[name]
    dec = GestureDecoder(consecutive=n)
    # transitional junk (< N frames) between gestures, nothing before / after
    frames = [(None, None)] * 4
    for pr in seq:
        frames += [pr] * hold + [("1", None)] * (n - 1)
    frames += [(None, None)] * 5
    out = dec.feed(frames, [i / 15 for i in range(len(frames))])
    assert [i["text"] for i in out] == [text]
    ins = out[0]
    assert ins["mode"] == mode and ins["actions"] == actions
    assert ins["start_frame"] == 4 and ins["end_frame"] < len(frames)
    assert ins["start_s"] == pytest.approx(4 / 15) and ins["end_s"] == pytest.approx(ins["end_frame"] / 15)
    assert dec.state()["state"] == "IDLE"


def test_flicker_shorter_than_n_never_changes_state():
    rng = random.Random(3)
    n = 6
    dec = GestureDecoder(consecutive=n)
    dec.feed(expand_pairs([("0", "0")], n))  # STOP registered
    before = dec.state()
    toks = list(TOKENS) + [None]
    for _ in range(400):
        k = rng.randint(1, n - 1)
        pr = sep = ("2", "ok")  # one frame of `sep` between runs, so runs never merge
        while pr == sep:
            pr = (rng.choice(toks), rng.choice(toks))
        for _ in range(k):
            assert dec.step(*pr).registered is None
        assert dec.step(*sep).registered is None
    st = dec.state()
    assert st["partial"] == before["partial"] == "STOP" and st["state"] == "STOP"
    assert dec.instructions == []


def test_holding_does_not_repeat_but_a_new_pair_does():
    dec = GestureDecoder(consecutive=3)
    seq = [("0", "0")] * 3 + [("5", "5")] * 3 + [("ok", "5")] * 30 + [("ok", "0")] * 3 + [("ok", "ok")] * 3
    assert [i["text"] for i in dec.feed(seq)] == ["STOP HOVER 5 0 GO"]
    # two equal digits: lower the hands (a stable empty observation) in between
    dec = GestureDecoder(consecutive=3)
    seq = (
        [("0", "0")] * 3
        + [("5", "5")] * 3
        + [("ok", "5")] * 3
        + [(None, None)] * 3
        + [("ok", "5")] * 3
        + [("ok", "ok")] * 3
    )
    assert [i["actions"] for i in dec.feed(seq)] == [[{"task": "HOVER", "duration_s": 55}]]
    # a short dropout (< N) does not count as a repeat
    dec = GestureDecoder(consecutive=3)
    seq = (
        [("0", "0")] * 3
        + [("5", "5")] * 3
        + [("ok", "5")] * 3
        + [(None, None)] * 2
        + [("ok", "5")] * 3
        + [("ok", "ok")] * 3
    )
    assert [i["text"] for i in dec.feed(seq)] == ["STOP HOVER 5 GO"]


def test_unmapped_and_out_of_grammar_pairs_are_ignored():
    dec = GestureDecoder(consecutive=2)
    seq = [("5", "5"), ("ok", "ok"), ("ok", "3")]  # from IDLE: no start token → nothing
    seq += [("0", "0"), ("3", "4"), ("left", "ok"), ("ok", "ok"), ("3", "pic"), ("5", "5"), ("ok", "ok")]
    out = dec.feed(expand_pairs(seq, 2))
    # STOP then GO without a task is incomplete; PARAM is not a STOP-mode token; HOVER GO completes
    assert [i["text"] for i in out] == ["STOP HOVER GO"]


def test_exec_needs_a_known_program_and_restart_on_start_token():
    dec = GestureDecoder(consecutive=2)
    seq = [
        ("0", "0"),
        ("pic", "2"),
        ("ok", "ok"),
        ("ok", "0"),
        ("ok", "ok"),
        ("pic", "0"),
        ("pic", "pic"),
        ("ok", "ok"),
    ]
    out = dec.feed(expand_pairs(seq, 2))
    # EXEC GO without a number, EXEC 0 (unknown program) are refused; CONTD restarts
    assert [i["text"] for i in out] == ["CONTD SNAP GO"]


def _runs(frames, n):
    runs, i = [], 0
    while i < len(frames):
        j = i
        while j < len(frames) and frames[j] == frames[i]:
            j += 1
        if j - i >= n:
            runs.append((i, j - 1, frames[i]))
        i = j
    return runs


def test_random_gesture_fuzz_never_produces_an_instruction_outside_the_mapping():
    rng = random.Random(0)
    toks = list(TOKENS) + [None]
    iset = load_instruction_set()
    n = 3
    frames = []
    while len(frames) < 60_000:
        frames += [(rng.choice(toks), rng.choice(toks))] * rng.randint(1, 2 * n)
    dec = GestureDecoder(consecutive=n)
    out = dec.feed(frames)
    assert out, "the fuzz should complete some instructions"
    runs = _runs(frames, n)
    for ins in out:
        if ins["mode"] == "MENU":
            assert ins["pairs"][0] == ["ok", "ok"] and ins["pairs"][1][0] == ins["pairs"][1][1]
            continue
        assert ins["tokens"][0] in START_TOKENS and ins["tokens"][-1] == "GO"
        for pr, tok in zip(ins["pairs"], ins["tokens"]):
            kind, value = MAPPING[tuple(pr)]
            assert token_text(kind, value) == tok
        # every pair was really held >= N frames, in order, inside the span
        pos = ins["start_frame"]
        for pr in ins["pairs"]:
            hit = [r for r in runs if r[2] == tuple(pr) and r[1] >= pos and r[0] <= ins["end_frame"]]
            assert hit, (ins["text"], pr)
            pos = hit[0][0]
        mode = iset.modes[ins["mode"]]
        for k, a in enumerate(ins["actions"]):
            if a["task"] == "PARAM":
                assert mode.params and a["param"] in iset.params
            else:
                assert a["task"] in (mode.tasks if k == 0 else iset.and_tasks)
            if a["task"] == "EXEC":
                assert a["program"] in iset.programs


def test_menu_selection():
    dec = GestureDecoder(consecutive=3)
    out = dec.feed([("ok", "ok")] * 9 + [("3", "3")] * 7)
    assert [(i["mode"], i["menu"], i["text"]) for i in out] == [("MENU", 3, "MENU 3")]
    assert out[0]["start_frame"] == 0 and out[0]["end_frame"] == 11
    # a different pair disarms; {0,0} is STOP, not a menu number
    dec = GestureDecoder(consecutive=3)
    assert dec.feed([("ok", "ok")] * 3 + [("2", "4")] * 3 + [("3", "3")] * 3) == []
    # GO of an instruction does not arm the menu
    dec = GestureDecoder(consecutive=2)
    out = dec.feed(expand_pairs([("0", "0"), ("5", "5"), ("ok", "ok"), ("2", "2")], 2))
    assert [i["text"] for i in out] == ["STOP HOVER GO"]
    dec = GestureDecoder(consecutive=3, menu=False)
    assert dec.feed([("ok", "ok")] * 3 + [("3", "3")] * 3) == []


def test_user_instruction_file(tmp_path):
    path = tmp_path / "mine.toml"
    body = open(load_instruction_set().source, encoding="utf-8").read().replace("consecutive = 10", "consecutive = 4")
    body = body.replace('tasks = ["SNAP"]', 'tasks = ["SNAP", "HOVER"]')
    path.write_text(body, encoding="utf-8")
    iset = load_instruction_set(path)
    assert iset.consecutive == 4 and "HOVER" in iset.modes["CONTD"].tasks
    dec = GestureDecoder(instruction_set=iset)
    assert dec.consecutive == 4
    out = dec.feed(expand_pairs([("pic", "0"), ("5", "5"), ("ok", "ok")], 4))
    assert [i["text"] for i in out] == ["CONTD HOVER GO"]
    bad = tmp_path / "bad.toml"
    bad.write_text('[tasks.DANCE]\nargument = "duration_s"\n', encoding="utf-8")
    with pytest.raises(InstructionSetError, match="DANCE"):
        load_instruction_set(bad)
