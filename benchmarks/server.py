"""Hint-server throughput and latency through ``POST /v1/hints`` and ``POST /v1/hint``.

Starts ``hint-server`` (mock backend) as its own process and loads it with ``wrk`` (Debian's
``wrk`` package: a C load generator, so that the client costs the 2-core machine little):

- cache hits: the same distinct states every request, after one warm-up pass, in batches of
  1, 16 and 64, against the in-process cache and against Redis;
- mock-backend misses: single-hint requests whose states are all different.

Prints a table and writes it into BENCHMARKS.md with the machine, commit and command.

    python benchmarks/server.py [--seconds 10] [--redis-url redis://127.0.0.1:6379/0]
"""

from __future__ import annotations

import argparse
import os
import random
import re
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import httpx
import orjson

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
from benchmarks.report import machine, update_section  # noqa: E402

TARGETS = (
    "Targets: at least 50,000 cached hints/s in batches of 64 with p99 under 20 ms, and at "
    "least 2,000 single-hint requests/s. Misses are bounded by the micro-batcher's "
    "`max_wait_ms` (5 ms): with few connections each batch waits out its window."
)

WRK_SCRIPT = """
local bodies = {}
for line in io.lines(os.getenv("BODIES")) do bodies[#bodies + 1] = line end
local i = 0
request = function()
  i = i % #bodies + 1
  return wrk.format("POST", os.getenv("ROUTE"), {["Content-Type"] = "application/json"}, bodies[i])
end
"""


@dataclass
class Result:
    case: str
    cache: str
    batch: int
    connections: int
    requests_per_s: float
    p50_ms: float
    p99_ms: float
    hit_ratio: float

    @property
    def hints_per_s(self) -> float:
        return self.requests_per_s * self.batch


def state(rng: random.Random) -> dict[str, object]:
    image = [[[1, 0, 0] for _ in range(7)] for _ in range(7)]
    for x in range(7):
        image[x][0] = [2, 5, 0]
    for _ in range(3):
        image[rng.randrange(7)][rng.randrange(1, 6)] = [rng.choice((5, 6, 7)), rng.randrange(6), 0]
    return {"image": image, "direction": rng.randrange(4)}


def request(rng: random.Random) -> dict[str, object]:
    return {
        "domain": "minigrid",
        "state": state(rng),
        "goal": rng.choice(("go to the red ball", "go to the blue key", "pick up the box")),
        "history": [rng.choice(("left", "right", "forward")) for _ in range(5)],
        "deadline_ms": 1000,
    }


def write_bodies(path: Path, batch: int, count: int, seed: int) -> None:
    rng = random.Random(seed)
    with path.open("wb") as out:
        for _ in range(count):
            if batch == 1:
                out.write(orjson.dumps(request(rng)) + b"\n")
            else:
                out.write(orjson.dumps({"requests": [request(rng) for _ in range(batch)]}) + b"\n")


class Server:
    def __init__(self, port: int, cache_url: str | None) -> None:
        env = {**os.environ, "HINT_PORT": str(port), "HINT_LOG_LEVEL": "warning"}
        env.pop("HINT_API_KEY", None)
        if cache_url:
            env["HINT_CACHE_URL"] = cache_url
        self.url = f"http://127.0.0.1:{port}"
        self.process = subprocess.Popen([sys.executable, "-m", "hint_server.cli"], env=env)
        for _ in range(300):
            try:
                if httpx.get(f"{self.url}/readyz").status_code == 200:
                    return
            except httpx.TransportError:
                time.sleep(0.05)
        raise RuntimeError("hint-server did not start")

    def counter(self, name: str) -> float:
        text = httpx.get(f"{self.url}/metrics").text
        return sum(float(m) for m in re.findall(rf"^{re.escape(name)} (\S+)$", text, re.M))

    def stop(self) -> None:
        self.process.terminate()
        self.process.wait(timeout=30)


def wrk(url: str, route: str, bodies: Path, seconds: int, connections: int) -> tuple[float, ...]:
    with tempfile.NamedTemporaryFile("w", suffix=".lua", delete=False) as script:
        script.write(WRK_SCRIPT)
    env = {**os.environ, "BODIES": str(bodies), "ROUTE": route}
    out = subprocess.run(
        ["wrk", "-t1", f"-c{connections}", f"-d{seconds}s", "--latency", "-s", script.name, url],
        env=env,
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    os.unlink(script.name)
    rps = float(re.search(r"Requests/sec:\s+([\d.]+)", out).group(1))  # type: ignore[union-attr]
    errors = re.search(r"Non-2xx or 3xx responses: (\d+)", out)
    if errors:
        raise RuntimeError(f"{errors.group(1)} error responses:\n{out}")

    def percentile(p: str) -> float:
        value, unit = re.search(rf"{p}%\s+([\d.]+)(us|ms|s)", out).groups()  # type: ignore[union-attr]
        return float(value) * {"us": 0.001, "ms": 1.0, "s": 1000.0}[unit]

    return rps, percentile("50"), percentile("99")


def run_case(
    server: Server, case: str, cache: str, batch: int, seconds: int, connections: int, workdir: Path
) -> Result:
    route = "/v1/hint" if batch == 1 else "/v1/hints"
    bodies = workdir / f"{case}-{batch}-{connections}.jsonl"
    hits_before = server.counter('hintrl_cache_lookups_total{result="hit"}')
    misses_before = server.counter('hintrl_cache_lookups_total{result="miss"}')
    if case == "hit":
        write_bodies(bodies, batch, 16, seed=batch)
        for line in bodies.read_bytes().splitlines():  # warm the cache
            httpx.post(server.url + route, content=line).raise_for_status()
        hits_before = server.counter('hintrl_cache_lookups_total{result="hit"}')
        misses_before = server.counter('hintrl_cache_lookups_total{result="miss"}')
    else:
        # Fresh states for every run (seeded by connections too), more than wrk can send.
        write_bodies(bodies, batch, 8000 * seconds, seed=1000 + 100 * connections + batch)
    rps, p50, p99 = wrk(server.url, route, bodies, seconds, connections)
    hits = server.counter('hintrl_cache_lookups_total{result="hit"}') - hits_before
    misses = server.counter('hintrl_cache_lookups_total{result="miss"}') - misses_before
    return Result(case, cache, batch, connections, rps, p50, p99, hits / max(1.0, hits + misses))


def table(results: list[Result]) -> str:
    lines = [
        "| case | cache | batch | conns | requests/s | hints/s | p50 ms | p99 ms | hit ratio |",
        "|---|---|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for r in results:
        lines.append(
            f"| {r.case} | {r.cache} | {r.batch} | {r.connections} | {r.requests_per_s:,.0f} | "
            f"{r.hints_per_s:,.0f} | {r.p50_ms:.2f} | {r.p99_ms:.2f} | {r.hit_ratio:.2f} |"
        )
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seconds", type=int, default=10)
    parser.add_argument("--connections", type=int, default=4)
    parser.add_argument("--redis-url", default="redis://127.0.0.1:6379/0")
    parser.add_argument("--port", type=int, default=8765)
    parser.add_argument("--no-write", action="store_true", help="print only")
    args = parser.parse_args()
    if shutil.which("wrk") is None:
        sys.exit("wrk is not installed: apt-get install wrk")

    results: list[Result] = []
    with tempfile.TemporaryDirectory() as tmp:
        workdir = Path(tmp)
        for cache, url in (("memory", None), ("redis", args.redis_url)):
            if url:
                import redis

                redis.Redis.from_url(url).flushdb()
            server = Server(args.port, url)
            try:
                for batch in (1, 16, 64):
                    results.append(
                        run_case(
                            server, "hit", cache, batch, args.seconds, args.connections, workdir
                        )
                    )
                    print(table(results[-1:]).splitlines()[-1], flush=True)
                # Misses wait up to max_wait_ms for company: more connections, fuller batches.
                for connections in (args.connections, 8 * args.connections):
                    results.append(
                        run_case(
                            server, "miss (mock)", cache, 1, args.seconds, connections, workdir
                        )
                    )
                    print(table(results[-1:]).splitlines()[-1], flush=True)
            finally:
                server.stop()

    report = (
        f"{machine()}\n\nCommand: `python benchmarks/server.py --seconds {args.seconds} "
        f"--connections {args.connections}`; one uvicorn worker, mock backend, wrk with one "
        f"thread on the same machine.\n\n{table(results)}\n\n{TARGETS}\n"
    )
    print("\n" + report)
    if not args.no_write:
        update_section(ROOT / "BENCHMARKS.md", "server", "Hint server", report)


if __name__ == "__main__":
    main()
