"""The hopping study end to end: through real processes, in-process, and recomputed from its bags."""

from __future__ import annotations

import json
import pathlib
import subprocess
import sys

import numpy as np
import pytest

pytestmark = [pytest.mark.process, pytest.mark.slow]

FREQUENCY = 2.0


@pytest.fixture(scope="module")
def studies(tmp_path_factory):
    """A 2-cycle study over ROS (separate processes) and the same in-process."""
    out = {}
    for mode in ("ros", "in_process"):
        folder = tmp_path_factory.mktemp(mode)
        argv = [sys.executable, "-m", "biobiped_bringup.cli", "hop", "--cycles", "2", "--out", str(folder)]
        if mode == "in_process":
            argv.append("--in-process")
        done = subprocess.run(argv, capture_output=True, text=True, timeout=600)
        assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
        out[mode] = (folder, done.stdout)
    return out


def test_the_study_leaves_its_files_and_prints_the_summary(studies):
    folder, stdout = studies["ros"]
    for name in ("metrics.json", "report.md", "joint_angles.png", "motor_angles.png", "motor_voltage.png",
                 "motor_current.png", "grf_per_cycle.png", "tendon_forces.png", "model_based_plan.npz"):
        assert (folder / name).is_file(), name
    assert "Table 2 (model based minus open loop, left leg)" in stdout and "duty factor" in stdout
    metrics = json.loads((folder / "metrics.json").read_text())
    for run in ("open_loop", "model_based"):
        keys = {"bag", "duty_factor", "hop_height_m", "electrical_energy_J", "cycles", "frequency_hz"}
        assert keys <= set(metrics["runs"][run])
        assert (folder / "bags" / run / "metadata.yaml").is_file()
    assert set(metrics["table2"]) == set(metrics["paper_table2"]) == {"sigma_q_deg", "sigma_theta_deg",
                                                                      "sigma_u_V", "sigma_i_A"}
    report = (folder / "report.md").read_text()
    assert "duty factor" in report and "0.26" in report and "![joint_angles.png](joint_angles.png)" in report
    assert "evaluation window" in report, "the definitions are written down"


def test_in_process_gives_the_same_metrics_as_the_ros_path(studies):
    ros = json.loads((studies["ros"][0] / "metrics.json").read_text())
    local = json.loads((studies["in_process"][0] / "metrics.json").read_text())
    for key in ("table2", "drives", "slack"):
        assert ros[key] == local[key], key
    for run in ("open_loop", "model_based"):
        for key in ("duty_factor", "hop_height_m", "electrical_energy_J", "hop_height_per_cycle_m"):
            assert ros["runs"][run][key] == local["runs"][run][key], (run, key)


def _joint_samples(bag, duration):
    """Left hip/knee/ankle positions and the left foot's contact flag per stamp, read with the MCAP
    library and its ROS 2 decoder alone (no project code, no rosbags), the first copy of each stamp,
    up to the run's planned ``duration`` [s] after the first stamp (the controller may stop a period
    late; that period is not the run's)."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    q, contact = {}, {}
    with open(next(pathlib.Path(bag).glob("*.mcap")), "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for _, channel, _, msg in reader.iter_decoded_messages(topics=["/joint_states", "/biobiped/contacts"]):
            ns = msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec
            if channel.topic == "/joint_states":
                names = list(msg.name)
                q.setdefault(ns, [msg.position[names.index(j)] for j in ("left_hip", "left_knee", "left_ankle")])
            else:
                contact.setdefault(ns, bool(msg.in_contact[list(msg.name).index("left_foot")]))
    stamps = sorted(set(q) & set(contact))
    stamps = [s for s in stamps if s - stamps[0] <= round(duration * 1e9)]
    return np.array(stamps), np.array([q[s] for s in stamps]), np.array([contact[s] for s in stamps])


def test_metrics_are_recomputable_from_the_bags_alone(studies):
    folder, _ = studies["ros"]
    metrics = json.loads((folder / "metrics.json").read_text())
    duration = metrics["runs"]["open_loop"]["cycles"] / metrics["runs"]["open_loop"]["frequency_hz"]
    samples = {run: _joint_samples(folder / "bags" / run, duration) for run in ("open_loop", "model_based")}
    # window: from the end of the first cycle to the end of the run (report.md's definition)
    stamps, q_open, contact_open = samples["open_loop"]
    period = np.median(np.diff(stamps)) * 1e-9
    start = int(round(1.0 / FREQUENCY / period))
    end = ((len(stamps) - 1) // start) * start
    duty = contact_open[start:end].mean()
    assert duty == pytest.approx(metrics["runs"]["open_loop"]["duty_factor"], abs=1e-12)
    _, q_model, _ = samples["model_based"]
    n = min(len(q_open), len(q_model))
    sigma_q = np.degrees(np.std(q_model[start:n] - q_open[start:n], axis=0))
    for j, joint in enumerate(("hip", "knee", "ankle")):
        assert sigma_q[j] == pytest.approx(metrics["table2"]["sigma_q_deg"][joint], rel=1e-9, abs=1e-12)


def test_bad_study_arguments_are_refused_clearly(tmp_path):
    for argv, pattern in ((["--cycles", "1"], "--cycles must be at least 2"),
                          (["--set", "structures.vas.stiffness=-5"], "structures.vas.stiffness: -5.0 is out of range"),
                          (["--set", "controller.mode=magic"], "controller: mode: 'magic' is not valid")):
        done = subprocess.run([sys.executable, "-m", "biobiped_bringup.cli", "hop", "--in-process", "--out",
                               str(tmp_path / "x"), *argv], capture_output=True, text=True, timeout=120)
        assert done.returncode == 2 and pattern in done.stderr, done.stderr


def test_the_study_reads_the_node_sections_of_its_config_file(tmp_path):
    """`biobiped hop --config FILE` plans and controls with FILE's planning_node and
    controller_node sections (what the nodes themselves read); the repository's file states the
    defaults; a bad value names the file and the key."""
    import yaml

    from biobiped_bringup.configs import controller_config, planning_config
    from biobiped_control.config import ControllerConfig
    from biobiped_model.config import default_config_path
    from biobiped_model.params import ConfigError
    from biobiped_planning.config import PlanningConfig

    assert planning_config(None, [], 2.0, 10) == PlanningConfig()
    assert controller_config(None, "feedforward_pd", []) == ControllerConfig()
    doc = yaml.safe_load(default_config_path().read_text())
    doc["planning_node"]["ros__parameters"]["planning"]["excitation"]["phase_deg"] = 12.5
    doc["controller_node"]["ros__parameters"]["controller"]["limits"]["current"] = 7.0
    custom = tmp_path / "custom.yaml"
    custom.write_text(yaml.safe_dump(doc))
    assert planning_config(str(custom), [], 2.0, 3).excitation.phase_deg == 12.5
    assert planning_config(str(custom), ["planning.excitation.phase_deg=1.0"], 2.0, 3).excitation.phase_deg == 1.0
    assert controller_config(str(custom), "pd", []).limits.current == 7.0
    doc["planning_node"]["ros__parameters"]["planning"]["slack_tension"] = -1.0
    custom.write_text(yaml.safe_dump(doc))
    with pytest.raises(ConfigError, match=r"custom\.yaml \(planning_node\).*slack_tension: -1\.0 is out of range"):
        planning_config(str(custom), [], 2.0, 3)


def test_the_study_plans_from_the_recorded_joint_angles_alone(tmp_path):
    """--reference positions: the model-based plan from run 1's joint angles alone (Step 1, the
    prescribed method, then Step 2) instead of its angles and torques; a short run, checked for
    what it did, not for the figures (docs/planning.md records how far they are from the open loop's)."""
    from biobiped_bringup.study import run_study
    from biobiped_model.config import load_plant_config
    from biobiped_model.trajectory import MotorTrajectory
    from biobiped_planning.config import PlanningConfig
    from biobiped_planning.reference import from_bag
    from biobiped_planning.steps import step2

    result = run_study(cycles=2, in_process=True, out=str(tmp_path / "positions"), root=tmp_path,
                       reference="positions", ideal=True)
    assert result["plan_from"] == {"reference": "positions", "step1": "prescribed"}
    plan = MotorTrajectory.load(tmp_path / "positions" / "model_based_plan.npz")
    recorded = from_bag(result["runs"]["open_loop"]["bag"]).until(1.0)
    np.testing.assert_allclose(plan.joint_position, recorded.position, atol=1e-9)   # q_hat is the recording's q
    # its torques are Step 1's, not the recording's (which the paper's route takes as they are)
    paper_route = step2(recorded, load_plant_config().ideal(),
                        PlanningConfig())
    assert not np.allclose(plan.joint_torque, paper_route.joint_torque)
    # the same motion's torques, apart from the feet's stick-slip history (docs/planning.md): measured 0.89
    assert np.corrcoef(plan.joint_torque[:, 1], paper_route.joint_torque[:, 1])[0, 1] > 0.8
    with pytest.raises(Exception, match="--reference 'torques'"):
        run_study(cycles=2, in_process=True, out=str(tmp_path / "bad"), root=tmp_path, reference="torques")


def test_the_study_bags_open_in_foxglove_s_parsers_with_the_robot_s_scene(studies):
    """The ROS path's bags are the sim's own (its tap writes the scene); the in-process bags have
    the same scene; both read by Foxglove's own MCAP and ROS 2 parsers."""
    from foxglove_parsers import check_scene_bag, read_with_foxglove

    from biobiped_data.bags import bag_info

    for mode in ("ros", "in_process"):
        bag = studies[mode][0] / "bags" / "model_based"
        periods = next(t.count for t in bag_info(bag).topics if t.topic == "/joint_states")
        check_scene_bag(bag, periods)
    ros = read_with_foxglove(studies["ros"][0] / "bags" / "model_based")["scene"]
    local = read_with_foxglove(studies["in_process"][0] / "bags" / "model_based")["scene"]
    assert [f["stamp"] for f in ros] == [f["stamp"] for f in local]
    np.testing.assert_allclose([f["trunkZ"] for f in ros], [f["trunkZ"] for f in local], atol=1e-12)


def test_the_report_page_is_whole_and_renders_in_a_real_browser(studies, tmp_path):
    """report.html: one self-contained page; headless Chromium parses its tables, every image and
    video it embeds decodes, and its screenshot is not blank."""
    import io

    import imageio_ffmpeg
    from PIL import Image

    from biobiped_data import report_html

    folder, stdout = studies["ros"]
    page = folder / "report.html"
    assert page.is_file() and "report.html" in stdout
    text = page.read_text()
    assert "src=\"joint_angles.png\"" not in text and "href=\"side_by_side.mp4\"" not in text, "nothing left to fetch"
    _, missing = report_html.render_html((folder / "report.md").read_text(), folder, "check")
    assert missing == [], f"report.md refers to files that are not there: {missing}"
    media = report_html.embedded_media(text)
    images = [m for m in media if m[0] == "img"]
    videos = [m for m in media if m[0] == "video"]
    pictures = (folder / "filmstrip.png").is_file()
    assert len(images) >= 7 + pictures and len(videos) == (3 if pictures else 0), (len(images), len(videos))
    for _, kind, data in images:
        assert kind == "image/png"
        Image.open(io.BytesIO(data)).verify()
    for k, (_, kind, data) in enumerate(videos):
        assert kind == "video/mp4"
        clip = tmp_path / f"video{k}.mp4"
        clip.write_bytes(data)
        reader = imageio_ffmpeg.read_frames(str(clip))
        meta = next(reader)
        first = next(reader)
        assert len(first) == meta["size"][0] * meta["size"][1] * 3, "a first frame decodes"
        reader.close()

    chromium = report_html.find_chromium()
    if chromium is None:
        why = pathlib.Path(__file__).resolve().parents[1] / "log" / "chromium.txt"
        reason = why.read_text().strip() if why.is_file() else "scripts/bootstrap.sh did not say why"
        pytest.skip(f"no Chromium to open report.html: {reason}")
    parsed = report_html.dom(page, chromium=chromium)
    assert parsed.count("<table") >= 3 and "Table 2" in parsed, "the tables are in the page the browser parsed"
    shot = report_html.screenshot(page, tmp_path / "report.png", chromium=chromium)
    pixels = np.asarray(Image.open(shot).convert("RGB"), dtype=float)
    assert pixels.shape[1] == 1280
    not_white = np.mean(np.any(pixels < 235, axis=2))
    assert pixels.std() > 20 and not_white > 0.05, (pixels.std(), not_white)
