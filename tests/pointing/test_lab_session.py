"""The lab's own session, rehearsed: a person at the keyboard, no simulator truth.

A lab-style config (the lab's `[serial]` / `[can]` section with its camera table, the lens
height measured for the camera evaluation), a calibration file the wizard wrote, and a person
played through a pseudo-terminal (tests/pointing/person.py) who watches the arm through the
camera frame the terminal names and presses keys as their own judgement says. The emulated
backends stand in for the chain and the drives, as the deployment commands of docs/your-arm.md run
against them. On serial-emu the person's session is compared with the scripted
demonstrator's on the same config and the same camera evaluation (its spots come from the
evaluation's seed alone); on can-emu the same session runs through the CiA 402 code.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pexpect
import pytest

from tests.pointing.person import Eyesight, play
from tests.pointing.run_helpers import FAST_ARM, command, metrics, pointing, quick_run
from tests.terminal import terminal

pytestmark = pytest.mark.slow

LAB = {
    "serial-emu": """\
backend = "serial"
[serial]
port = "/dev/serial/by-id/usb-FTDI_USB__-__Serial_Converter_FT4TFSV1-if00-port0"
baudrate = 1000000
[serial.camera]
kind = "usb"
device = "/dev/v4l/by-id/usb-046d_HD_Pro_Webcam_C920-video-index0"
""",
    "can-emu": """\
backend = "can"
[can]
interface = "socketcan"
channel = "can0"
bitrate = 1000000
[can.camera]
kind = "usb"
device = "/dev/v4l/by-id/usb-046d_HD_Pro_Webcam_C920-video-index0"
""",
}
# The lens 1 m above the table, as a tape says (the sim's camera height). Kept short: babbling
# cut at 100 stimuli (logged as unsaturated), the quick run's arm (`FAST_ARM`), no recording;
# the person's and the scripted sessions run alike, so they are compared on the same terms.
EVALUATION = "\n" + FAST_ARM + """\
[learner]
max_stimuli_per_stage = 100
[evaluation]
camera_height_m = 1.0
camera_reach_targets = 5
camera_point_targets = 5
[record]
enabled = false
figures = false
"""
EPISODES = "2"
# Not a bound on how long a session takes: a prompt the person never recognises fails the test
# instead of hanging it.
BACKSTOP_S = 900


def _lab(tmp_path: Path, backend: str) -> tuple[Path, Path]:
    config = tmp_path / "pointing.toml"
    config.write_text(LAB[backend] + EVALUATION)
    calibration = tmp_path / "calibration.toml"
    wizard = command("calibrate", "--config", str(config), "--backend", backend, "--auto", "--out", str(calibration))
    assert wizard.returncode == 0, wizard.stderr
    return config, calibration


def _person_session(config: Path, calibration: Path, backend: str, out: Path) -> tuple[int, bytes, dict]:
    child = terminal("run", "--config", str(config), "--backend", backend, "--calibration", str(calibration),
                     "--demonstrator", "person", "--episodes", EPISODES, "--out", str(out),
                     timeout=BACKSTOP_S, dimensions=(50, 200))
    eyes = Eyesight.of(calibration, lens_height_m=1.0, plane_height_m=0.06, object_height_m=0.015)
    session = play(child, eyes)
    child.close()
    return child.exitstatus, bytes(session.said), {"attempts": session.attempts, "pointed": session.pointed,
                                                   "view": session.view}


# On the serial line, where the scripted comparison runs too; the person's code is the same on
# every backend, and the CAN protocol's runs are covered by the can-emu drills and contract suite.
@pytest.mark.parametrize("backend", ["serial-emu"])
def test_a_person_rehearses_the_lab_session_through_the_real_protocol_code(tmp_path, backend):
    config, calibration = _lab(tmp_path, backend)
    code, said, seen = _person_session(config, calibration, backend, tmp_path / "person")
    text = said.decode(errors="replace")
    assert code == 0, text[-3000:]
    m = metrics(tmp_path / "person")
    assert m["evaluation"]["method"] == "camera"
    assert (m["evaluation"]["n_reach"], m["evaluation"]["n_point"]) == (5, 5)
    # the person recognised pointing in every episode, by their own check, and the robot captured each time
    assert m["pointing"]["interactions"] == int(EPISODES) == seen["pointed"]
    assert all(m["pointing"]["episode_success"])
    assert seen["view"] == tmp_path / "person" / "view.jpg"
    # the terminal said where the session was and what happened
    for line in (f"[stage c, attempts · episode 1 of {EPISODES} · attempt 1] The arm stopped at",
                 "[stage b, reaching · placement 1] Put the object on the table somewhere the arm can reach",
                 "The hand covered the object.", "You recognised pointing after",
                 f"Episode {EPISODES} of {EPISODES} is over", "[evaluation, pointing target 5 of 5] Put the object"):
        assert line in text, line
    if backend != "serial-emu":
        return  # compared with the scripted run on one line only: the comparison is the learner's, not the wire's
    # the scripted demonstrator, on the same config and the same camera evaluation
    scripted = tmp_path / "scripted.toml"
    scripted.write_text(LAB[backend] + EVALUATION.replace("[evaluation]\n", '[evaluation]\nmethod = "camera"\n'))
    done = command("run", "--config", str(scripted), "--backend", backend, "--calibration", str(calibration),
                    "--demonstrator", "scripted", "--episodes", EPISODES, "--out", str(tmp_path / "scripted"))
    assert done.returncode == 0, done.stderr
    s = metrics(tmp_path / "scripted")
    assert s["evaluation"]["method"] == "camera"
    # Comparable learning: on the same five pointing spots, the person's map points within one
    # spot of the scripted one's (they agreed on every episode on serial-emu in our runs).
    assert m["evaluation"]["pointing_success_rate"] >= s["evaluation"]["pointing_success_rate"] - 0.2
    assert m["evaluation"]["reach_success_rate"] >= s["evaluation"]["reach_success_rate"] - 0.2
    assert abs(m["mran"]["neurons_final"] - s["mran"]["neurons_final"]) <= 3


def test_the_session_keeps_its_metrics_when_the_evaluation_is_left(tmp_path):
    """The person walks away during the evaluation (their input closes): the session is
    written whole, its evaluation recorded as stopped, and the run names the device."""
    config = tmp_path / "pointing.toml"
    config.write_text("[record]\nenabled = false\nfigures = false\n")
    child = terminal("run", "--config", str(config), "--demonstrator", "person", "--episodes", "1",
                     "--out", str(tmp_path / "run"), timeout=BACKSTOP_S, dimensions=(50, 200))
    while True:
        found = child.expect([r"pointing at the object\? Type p", r"evaluation, reach target 1 of 10",
                              r"then press Enter", pexpect.EOF])
        if found == 0:
            child.sendline("p")  # the first attempt is taken as pointing: a careless person, but a session
        elif found == 1:
            child.expect(r"then press Enter\.")
            child.sendeof()
            child.expect(pexpect.EOF)
            break
        elif found == 2:
            child.sendline("")
        else:
            raise AssertionError("the run ended before its evaluation: " + child.before.decode(errors="replace"))
    child.close()
    said = child.before.decode(errors="replace")
    assert child.exitstatus == 1, said
    assert "device error: terminal: standard input closed" in said
    assert "the evaluation did not finish; the session's metrics are written" in said
    m = metrics(tmp_path / "run")
    assert m["finished"] and m["pointing"]["interactions"] == 1
    assert m["evaluation"]["status"] == "stopped" and m["evaluation"]["method"] == "camera"
    assert m["evaluation"]["pointing_success_rate"] is None


def test_evaluate_by_camera_a_finished_sim_run_agrees_with_the_truth(tmp_path):
    """`pointing evaluate DIR --method camera` on the sim: the scripted demonstrator puts the
    object at each spot; the camera's reading of it is compared, in Python, with the truth."""
    config = tmp_path / "short.toml"
    config.write_text(quick_run(evaluation="", record="enabled = false\n"))
    run_dir = tmp_path / "run"
    assert command("run", "--config", str(config), "--out", str(run_dir)).returncode == 0
    done = command("evaluate", str(run_dir), "--method", "camera", "--json")
    assert done.returncode == 0, done.stderr
    result = json.loads(done.stdout)
    assert result["method"] == "camera" and (result["n_reach"], result["n_point"]) == (10, 10)
    assert result["reach_success_rate"] is not None and result["pointing_success_rate"] is not None
    lab = tmp_path / "lab.toml"
    lab.write_text(LAB["serial-emu"])
    refused = command("run", "--config", str(lab), "--demonstrator", "scripted", "--out", str(tmp_path / "x"))
    assert refused.returncode == 2
    assert "demonstrator.kind: 'scripted' needs a simulated world" in refused.stderr
    assert not (tmp_path / "x").exists()


def _sim_person(*args: str) -> pexpect.spawn:
    return terminal("run", *args, timeout=BACKSTOP_S, dimensions=(50, 200))


def test_ctrl_c_at_a_prompt_stops_the_session_at_once_and_it_resumes_to_the_same_end(tmp_path):
    """A person who presses Ctrl-C while the terminal waits for them is not going to press
    Enter first: the run stops there (exit 130, checkpointed as the tick began) and the
    resumed session, answered alike, ends where the uninterrupted one does."""
    config = tmp_path / "pointing.toml"
    config.write_text(FAST_ARM + "[learner]\nmax_stimuli_per_stage = 100\n[evaluation]\nmethod = \"truth\"\n"
                      "reach_targets = 3\npoint_targets = 3\n[record]\nenabled = false\nfigures = false\n")
    calibration = tmp_path / "cal.toml"
    assert command("calibrate", "--auto", "--out", str(calibration)).returncode == 0
    eyes = Eyesight.of(calibration, lens_height_m=1.0, plane_height_m=0.06, object_height_m=0.015)
    common = ["--config", str(config), "--demonstrator", "person", "--episodes", "1"]

    whole = _sim_person(*common, "--out", str(tmp_path / "whole"))
    play(whole, eyes)
    whole.close()
    assert whole.exitstatus == 0

    stopped = _sim_person(*common, "--out", str(tmp_path / "stopped"))
    for _ in range(2):
        stopped.expect(r"then press Enter\.")
        stopped.sendline("")
    stopped.expect(r"placement 3\] Put the object")  # stage (b), waiting for the person
    stopped.sendintr()
    stopped.expect(pexpect.EOF)
    stopped.close()
    said = stopped.before.decode(errors="replace")
    assert stopped.exitstatus == 130, said
    assert "stopped by SIGINT" in said and "pointing run --resume" in said
    resumed = _sim_person("--resume", str(tmp_path / "stopped"))
    play(resumed, eyes)
    resumed.close()
    assert resumed.exitstatus == 0
    drop = {"wall_time_s"}
    assert ({k: v for k, v in metrics(tmp_path / "stopped").items() if k not in drop}
            == {k: v for k, v in metrics(tmp_path / "whole").items() if k not in drop})
