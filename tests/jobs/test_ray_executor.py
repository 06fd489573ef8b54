"""The Ray executor on a local two-worker cluster: same files as the plain executor, and a
job whose worker is killed mid-run still completes."""

from __future__ import annotations

import os
import signal
from pathlib import Path

import pytest
from helpers import DATASET_CONFIG, REPO, TOY_CONFIG, job_files, make_toy_asset, write_config

from pipeline import config
from pipeline.app import cli
from pipeline.jobs import ray_executor, runner

ray = pytest.importorskip(
    "ray", reason="ray is not installed (pip install -e '.[distributed]' runs these tests)"
)
psutil = pytest.importorskip("psutil", reason="psutil (a ray dependency) is not installed")

FRAMES = 8
ARGS = ["--quiet", "--resolution", "64x64", "--spp", "4"]


@pytest.fixture(scope="module")
def cluster():
    """One local Ray instance of two CPUs for the module (starting Ray takes seconds)."""
    ray.init(
        address="local",
        num_cpus=2,
        include_dashboard=False,
        log_to_driver=False,
        object_store_memory=2**28,
    )
    yield
    ray.shutdown()


@pytest.fixture(scope="module")
def job(tmp_path_factory) -> tuple[Path, Path]:
    """The toy job of ``FRAMES`` frames and its plain-executor output."""
    folder = tmp_path_factory.mktemp("ray")
    fields = {"asset": str(make_toy_asset(folder / "asset")), "root": str(folder / "plain")}
    text = TOY_CONFIG.format(**fields).replace("frames: 5", f"frames: {FRAMES}")
    path = write_config(folder, text)
    assert cli.main([str(path), *ARGS]) == 0
    return path, folder / "plain" / "toy"


def test_ray_two_workers_render_what_the_plain_executor_renders(cluster, job, tmp_path):
    path, plain = job
    out = tmp_path / "ray"
    argv = [str(path), *ARGS, "--output", str(out), "--executor", "ray", "--workers", "2"]
    assert cli.main([*argv, "--worker-cpus", "1"]) == 0
    assert job_files(out / "toy") == job_files(plain)
    assert len(job_files(plain)) > 2 * FRAMES


def _worker_pids() -> list[int]:
    """This test's Ray workers: the ones under this process (its own local Ray instance),
    not those of another Ray job on the machine."""
    me = os.getpid()
    pids = []
    for p in psutil.process_iter(["cmdline"]):
        if not any("RenderWorker" in part for part in p.info["cmdline"] or ()):
            continue
        try:
            if any(parent.pid == me for parent in p.parents()):
                pids.append(p.pid)
        except psutil.NoSuchProcess:
            continue
    return pids


def test_a_killed_worker_has_its_frames_retried_and_the_job_completes(cluster, job, tmp_path):
    path, plain = job
    cfg = config.load(str(path), {"output": str(tmp_path), "resolution": (64, 64), "spp": 4})
    killed, seen = [], set()

    def progress(total):
        def tick(done, index):
            pids = _worker_pids()
            seen.update(pids)
            if not killed:  # the first frame is in: both workers hold more chunks
                assert len(pids) == 2, pids
                os.kill(pids[0], signal.SIGKILL)
                killed.append(pids[0])

        return tick

    executor = ray_executor.RayExecutor(workers=2, worker_cpus=1)
    summary = runner.run(cfg, progress=progress, log=lambda m: None, executor=executor)
    assert killed and len(seen) == 3  # Ray restarted the killed worker, which went on
    assert sorted(summary.rendered) == list(range(FRAMES))
    assert job_files(tmp_path / "toy") == job_files(plain)


def test_ray_renders_a_data_set_like_the_plain_executor(cluster, tmp_path):
    path = write_config(tmp_path, DATASET_CONFIG.format(repo=REPO, root=tmp_path / "plain"))
    assert cli.main([str(path), "--quiet"]) == 0
    out = tmp_path / "ray"
    argv = [str(path), "--quiet", "--output", str(out), "--executor", "ray", "--workers", "2"]
    assert cli.main([*argv, "--worker-cpus", "1"]) == 0
    plain = job_files(tmp_path / "plain" / "faces")
    assert "segmentation/faces.000005.png" in plain
    assert job_files(out / "faces") == plain


def test_an_unreachable_cluster_is_a_one_line_error(job, capsys):
    import socket

    with socket.socket() as probe:  # a port that nothing listens on once closed
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    path, _ = job
    capsys.readouterr()
    assert cli.main([str(path), "--quiet", "--ray-address", f"127.0.0.1:{port}"]) == 4
    err = capsys.readouterr().err.strip()
    assert (
        err == f"run-pipeline: cannot reach the Ray cluster at 127.0.0.1:{port}: Connection refused"
    )


@pytest.mark.parametrize(
    "flags, message",
    [
        (["--workers", "2"], "--workers needs --executor ray"),
        (["--worker-cpus", "1"], "--worker-cpus needs --executor ray"),
        (["--executor", "local", "--ray-address", "h:1"], "--ray-address needs --executor ray"),
    ],
)
def test_ray_flags_without_ray_are_usage_errors(job, capsys, flags, message):
    with pytest.raises(SystemExit) as exit_info:
        cli.main([str(job[0]), *flags])
    assert exit_info.value.code == 2 and message in capsys.readouterr().err
