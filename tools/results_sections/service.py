"""The onboard service's cost (bench/bench_service.py: service.json) and CAN decoding
(bench/bench_decode.py: decode.json, decode_socketcan.json)."""

from __future__ import annotations

from .fmt import Json, Row, blocks, g, grouped, num, table, yes

DECODE_CASES = {
    "cantools_decode_message": "plain cantools `decode_message`, in memory (baseline)",
    "ingest_memory": "decode + map + sampler, in memory",
    "logreader_only": "python-can `LogReader` alone, candump file",
    "ingest_log_file": "the whole path from a candump file",
    "busy_ingest_memory": "busy bus: decode + map + sampler, in memory",
    "busy_logreader_only": "busy bus: `LogReader` alone",
    "busy_ingest_log_file": "busy bus: the whole path from a candump file",
    "busy_virtual_bus_no_filter": "busy bus: python-can virtual bus, no filters",
    "busy_virtual_bus_can_filters": "busy bus: python-can virtual bus, `can_filters`",
    "socketcan_busy_no_filter": "busy SocketCAN bus, no filters",
    "socketcan_busy_kernel_filter": "busy SocketCAN bus, kernel `can_filters`",
}


def service_rows(data: Json) -> list[list[str]]:
    """Measured, target, verdict and the same run's baseline per figure."""
    tick, mem, start = data["tick"], data["memory"], data["start"]
    t, ok = data["targets"], data["pass"]
    runs = [r["sim_s_per_s"] for r in tick.get("runs", [])]
    spread = f"runs {grouped(min(runs))}-{grouped(max(runs))}" if runs else ""
    ratio = tick["tick_p50_ms"] * 1e3 / data["tecm_step_us"]
    return [
        ["tick, p50 (sample to last Zenoh put)", f"{num(tick['tick_p50_ms'])} ms", "", "",
         f"{ratio:.0f}x one `Tecm.step` ({num(data['tecm_step_us'], 1)} us)"],
        ["tick, p99", f"{num(tick['tick_p99_ms'])} ms", f"<= {g(t['tick_p99_ms'])} ms",
         yes(ok["tick_p99_ms"]), ""],
        ["pipeline only, p50", f"{num(tick['pipeline_p50_ms'])} ms", "", "", ""],
        ["replay throughput (`--speed 0`)", f"{grouped(tick['sim_s_per_s'])} simulated s per s",
         f">= {grouped(t['sim_s_per_s'])}", yes(ok["sim_s_per_s"]), spread],
        [f"resident memory after {num(mem['simulated_s'] / 3600, 1)} simulated hours",
         f"{mem['rss_mb']:.0f} MB", f"<= {g(t['rss_mb'])} MB", yes(ok["rss_mb"]),
         f"imports alone: {mem['imports_only_rss_mb']:.0f} MB"],
        ["process start to the first forecast received", f"{num(start['first_publish_s'])} s",
         f"<= {g(t['first_publish_s'])} s", yes(ok["first_publish_s"]),
         f"`python -c pass`: {num(start['python_startup_s'])} s"],
    ]  # fmt: skip


def service(data: Json) -> str:
    """Section: tick latency, replay throughput, memory and start-up of the service."""
    machine = data.get("machine", {})
    caption = (
        "`python bench/bench_service.py`: the bundled CAN log "
        f"({grouped(data['tick']['ticks'])} ticks) replayed as fast as possible through the "
        "whole pipeline with the default config (two scenarios), the payloads put on a Zenoh "
        f"peer on loopback, medians over {len(data['tick'].get('runs', []))} runs; memory and "
        "start-up as deployed (without the optional `mf4` extra). Machine: "
        f"{machine.get('cpus', '-')} CPUs, 1-min load {num(machine.get('load_1min'), 1)}."
    )
    head = ["", "measured", "target", "holds", "beside it, same run"]
    return blocks(caption, table(head, service_rows(data)))


def service_headline(data: Json) -> list[Row]:
    """The tick's latency and the replay's throughput."""
    tick, t, ok = data["tick"], data["targets"], data["pass"]
    return [
        ("service tick (sample to last Zenoh put), p50 / p99",
         f"{num(tick['tick_p50_ms'])} / {num(tick['tick_p99_ms'])} ms",
         f"p99 <= {g(t['tick_p99_ms'])} ms", yes(ok["tick_p99_ms"])),
        ("service replay throughput (`--speed 0`)",
         f"{grouped(tick['sim_s_per_s'])} simulated s per s", f">= {grouped(t['sim_s_per_s'])}",
         yes(ok["sim_s_per_s"])),
    ]  # fmt: skip


def decode(data: Json) -> str:
    """Section: CAN ingestion throughput, in memory, from a file, on a busy bus."""
    cases = data["cases"]
    unmapped = cases["busy_ingest_memory"]["frames"] / cases["ingest_memory"]["frames"] - 1
    caption = (
        f"`python bench/bench_decode.py`: the bundled DBC's traffic for a synthetic "
        f"{g(data['drive_seconds'])} s drive, medians over {data['repeats']} interleaved rounds "
        f"(python-can {data['python_can']}); the busy bus adds {g(unmapped)} unmapped frames "
        "per mapped one. Targets: packtherm's in-memory path <= "
        f"{g(data['target_ratio_max'])}x plain cantools' time, the whole path from a candump "
        f"file >= {grouped(data['target_log_file_frames_per_s_min'])} frames/s."
    )
    rows = [
        [DECODE_CASES.get(k, k), grouped(c["frames"]), num(c["seconds"], 4),
         grouped(c["frames_per_s"])]
        for k, c in cases.items()
    ]  # fmt: skip
    ratio = data["ratio_ingest_vs_cantools_decode"]
    file_rate = cases["ingest_log_file"]["frames_per_s"]
    verdicts = (
        f"In-memory path: {num(ratio)}x plain cantools' time (target <= "
        f"{g(data['target_ratio_max'])}: {yes(ratio <= data['target_ratio_max'])}); from a file: "
        f"{grouped(file_rate)} frames/s (target >= "
        f"{grouped(data['target_log_file_frames_per_s_min'])}: "
        f"{yes(file_rate >= data['target_log_file_frames_per_s_min'])}); `can_filters` on the "
        f"virtual bus, which filters in Python: x{num(data['virtual_bus_filter_speedup'])}."
    )
    head = ["case", "frames", "median [s]", "frames/s"]
    return blocks(caption, table(head, rows), verdicts)


def decode_headline(data: Json) -> list[Row]:
    """The whole path's throughput from a candump file, and the in-memory path's cost."""
    rate = data["cases"]["ingest_log_file"]["frames_per_s"]
    ratio = data["ratio_ingest_vs_cantools_decode"]
    floor, ceiling = data["target_log_file_frames_per_s_min"], data["target_ratio_max"]
    return [
        ("CAN decode, candump file to 1 Hz samples; in memory against plain cantools",
         f"{grouped(rate)} frames/s; {num(ratio)}x cantools' time",
         f">= {grouped(floor)} frames/s; <= {g(ceiling)}x",
         yes(rate >= floor and ratio <= ceiling)),
    ]  # fmt: skip


def socketcan(data: Json) -> str:
    """Section: the kernel's `can_filters` on a real SocketCAN bus (in the vcan VM)."""
    caption = (
        "`python bench/bench_decode.py --socketcan vcan0` inside the vcan VM "
        "(`tools/vcan-vm/vcanvm.py`; the command is in the bench's docstring): can-utils "
        f"`canplayer` puts the busy mix on `{data['channel']}` at "
        f"{grouped(data['bus_rate_frames_per_s'])} frames/s for {g(data['bus_seconds'])} s, "
        "packtherm's socketcan source reads it with and without kernel `can_filters`; the "
        f"median of {data['repeats']} runs. Under software emulation: compare the two cases, "
        "not the absolute values. The bench records no target."
    )
    rows = [
        [DECODE_CASES.get(k, k), grouped(c["bus_frames"]), grouped(c["received"]),
         grouped(c["used"]), num(c["reader_cpu_s"]), grouped(c["frames_per_s"]),
         num(c["cpu_per_bus_second"])]
        for k, c in data["cases"].items()
    ]  # fmt: skip
    head = [
        "case", "bus frames", "received", "used", "reader CPU [s]", "bus frames per CPU s",
        "CPU s per bus s",
    ]  # fmt: skip
    saving = (
        f"Kernel `can_filters` cut the reader's CPU {num(data['kernel_filter_cpu_saving'], 1)}x."
    )
    return blocks(caption, table(head, rows), saving)
