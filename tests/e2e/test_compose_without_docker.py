"""``docker compose up`` without Docker: the compose file's services as local processes.

The test reads docker-compose.yml and runs what its services run: ``redis-server`` with the
redis service's flags, ``hint-server`` with the hint-server service's environment, the
server's healthcheck as the readiness gate, and two replicas of the trainer service's shell
command, each with its own ``HOSTNAME`` as Docker gives every container. Service addresses
(``redis:6379``, ``hint-server:8000``) point at these processes' loopback ports, volumes at
temporary folders. Like a ``.env`` for load tests, it sets ``HINT_BACKEND=mock`` and a short
``TRAINER_CONFIG``.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import httpx
import pytest
import yaml

from tests.compose_file import ROOT, LocalNetwork, environment, load_compose
from tests.helpers import free_port
from tests.processes import RedisProcess, stop_process, wait_until

SHORT_CONFIG = {
    "algo": "ppo",
    "frames": 512,
    "n_envs": 4,
    "processes": 1,
    "seeds": [0],
    "envs": ["BabyAI-GoToObj-v0"],
    "deadline_ms": 2000,
    "plot": False,
    "methods": [{"name": "llm f=1", "hints": "llm", "hint_every": 1}],
}


def start(command: list[str], env: dict[str, str], log: Path) -> subprocess.Popen[bytes]:
    bin_dir = str(Path(sys.executable).parent)  # hint-server and rl-trainer, as on the image
    path = f"{bin_dir}{os.pathsep}{os.environ.get('PATH', '')}"
    return subprocess.Popen(
        command,
        cwd=ROOT,  # the images' WORKDIR holds configs/ the same way
        env={**os.environ, **env, "PATH": path},
        stdout=log.open("wb"),
        stderr=subprocess.STDOUT,
        start_new_session=True,
    )


@pytest.mark.slow
def test_two_trainers_share_one_server_and_its_cache(tmp_path: Path) -> None:
    config = tmp_path / "short.yaml"
    config.write_text(yaml.safe_dump(SHORT_CONFIG))
    compose = load_compose({"HINT_BACKEND": "mock", "TRAINER_CONFIG": str(config)})
    services = compose["services"]
    network = LocalNetwork()

    redis_service = services["redis"]
    assert redis_service["command"][0] == "redis-server"
    redis = RedisProcess(redis_service["command"][1:])
    redis.start()
    network.expose("redis", 6379, redis.port)
    network.expose("hint-server", 8000, free_port())

    processes: list[subprocess.Popen[bytes]] = []
    try:
        server_env = {
            k: network.localize(v, own="hint-server")
            for k, v in environment(services["hint-server"]).items()
        }
        server_env["HINT_PORT"] = str(network.ports[("hint-server", 8000)])
        server_env["HINT_HOST"] = "127.0.0.1"  # loopback is all a test may open
        assert server_env["HINT_CACHE_URL"] == redis.url
        server_log = tmp_path / "hint-server.log"
        processes.append(start(services["hint-server"]["command"], server_env, server_log))
        healthcheck = [
            network.localize(w, own="hint-server")
            for w in services["hint-server"]["healthcheck"]["test"][1:]
        ]
        wait_until(
            lambda: subprocess.run(healthcheck, capture_output=True).returncode == 0,
            60,
            "the hint server's healthcheck did not pass",
        )

        trainer = services["trainer"]
        runs = tmp_path / "runs"  # the runs volume
        trainer_env = {k: network.localize(v) for k, v in environment(trainer).items()}
        trainer_env["RUNS_DIR"] = str(runs)
        logs = {name: tmp_path / f"{name}.log" for name in ("trainer-1", "trainer-2")}
        first = start(
            trainer["command"], trainer_env | {"HOSTNAME": "trainer-1"}, logs["trainer-1"]
        )
        processes.append(first)
        # The second replica starts once the first is training, so it finds its states cached.
        wait_until(
            lambda: any((runs / "trainer-1").rglob("episodes.csv")) or first.poll() is not None,
            120,
            "trainer-1 did not start training",
        )
        second = start(
            trainer["command"], trainer_env | {"HOSTNAME": "trainer-2"}, logs["trainer-2"]
        )
        processes.append(second)
        for name, process in (("trainer-1", first), ("trainer-2", second)):
            assert process.wait(timeout=240) == 0, logs[name].read_text()

        summaries = {
            name: json.loads(next((runs / name).rglob("summary.json")).read_text())
            for name in ("trainer-1", "trainer-2")
        }
        for name, summary in summaries.items():
            assert summary["frames"] == 512
            assert summary["client"]["client_id"] == name
            assert summary["client"]["failures"] == {}
        assert summaries["trainer-2"]["client"]["cache_hit_rate"] > 0

        server_url = f"http://127.0.0.1:{network.ports[('hint-server', 8000)]}"
        metrics = httpx.get(f"{server_url}/metrics", timeout=5).text
        for name, summary in summaries.items():
            answered = sum(summary["client"]["sources"].values())
            counted = sum(
                float(line.rsplit(" ", 1)[1])
                for line in metrics.splitlines()
                if line.startswith(f'hintrl_client_hints_total{{client="{name}"')
            )
            assert counted == answered > 0
        assert httpx.get(f"{server_url}/readyz", timeout=5).json()["cache"] == "ok"
        print(json.dumps({n: s["client"] for n, s in summaries.items()}, indent=1))
    finally:
        for process in reversed(processes):
            stop_process(process)
        redis.remove()
