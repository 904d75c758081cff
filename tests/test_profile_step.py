"""``benchmarks.profile_step``'s trace summary on a made-up XSpace with known figures."""

from benchmarks.profile_step import summarise, summarise_xspace


def test_summarise_xspace_reads_the_stream_lines_of_device_planes(tmp_path):
    """What ``jax.profiler.trace`` writes: kernels on the CUDA stream lines count; a device line
    that is not a stream (a derived "XLA Ops" line) is listed, not counted; a host plane is
    skipped. Busy time is the union of the kernels' intervals."""
    from jax.profiler import ProfileData

    def ev(mid, start_us, dur_us):
        return f"events {{ metadata_id: {mid} offset_ps: {int(start_us * 1e6)} duration_ps: {int(dur_us * 1e6)} }}"

    meta = "".join(f'event_metadata {{ key: {i} value {{ id: {i} name: "{n}" }} }} '
                   for i, n in ((1, "fusion.1"), (2, "gemm"), (3, "op"), (4, "inside")))
    # fusion.1 at [0, 10] and [20, 30], gemm at [5, 15] on another stream, "inside" at [21, 23]
    # within the second fusion: busy = [0, 15] ∪ [20, 30] = 25 µs, summed 32 µs
    text = (
        'planes { name: "/device:GPU:0" '
        f'lines {{ name: "Stream #7(compute)" timestamp_ns: 0 {ev(1, 0, 10)} {ev(1, 20, 10)} {ev(4, 21, 2)} }} '
        f'lines {{ name: "Stream #9(memcpy)" timestamp_ns: 0 {ev(2, 5, 10)} }} '
        f'lines {{ name: "XLA Ops" timestamp_ns: 0 {ev(3, 0, 100)} }} {meta}}} '
        f'planes {{ name: "/host:CPU" lines {{ name: "python" timestamp_ns: 0 {ev(3, 0, 100)} }} {meta}}}'
    )
    d = tmp_path / "plugins" / "profile" / "run"
    d.mkdir(parents=True)
    path = d / "t.xplane.pb"
    path.write_bytes(ProfileData.text_proto_to_serialized_xspace(text))
    s = summarise_xspace(str(path), top=2)
    assert s["device_processes"] == ["/device:GPU:0"] and s["events"] == 4
    assert s["busy_us"] == 25.0 and s["summed_event_us"] == 32.0
    assert [(r["name"], r["count"], r["total_us"]) for r in s["top"]] == [("fusion.1", 2, 20.0), ("gemm", 1, 10.0)]
    assert s["top"][0]["mean_us"] == 10.0
    assert s["lines"] == {"/device:GPU:0 Stream #7(compute)": 3, "/device:GPU:0 Stream #9(memcpy)": 1,
                          "/device:GPU:0 XLA Ops": 1}
    assert summarise(str(tmp_path), top=2) == s  # the newest xplane under the trace folder
    assert "error" in summarise(str(tmp_path / "none"), top=2)


def test_per_update_from_two_profiles():
    """Known figures: 100 → 300 updates add 400 events and 1,000 µs busy, so 2 events and 5 µs per
    update; the rest of a call is 900 − 100·5 = 400 µs; ops outside either top are left out."""
    import pytest

    from benchmarks.profile_step import per_update

    small = {"n": 8, "calls": 1, "updates_per_step": 100, "events": 600, "busy_us": 900.0,
             "top": [{"name": "gemm", "count": 100, "total_us": 300.0}, {"name": "roll", "count": 50, "total_us": 400.0}]}
    large = {"n": 8, "calls": 1, "updates_per_step": 300, "events": 1000, "busy_us": 1900.0,
             "top": [{"name": "gemm", "count": 300, "total_us": 900.0}, {"name": "roll", "count": 50, "total_us": 400.0},
                     {"name": "new", "count": 5, "total_us": 1.0}]}
    d = per_update(small, large)
    assert d["events_per_update"] == 2.0 and d["busy_us_per_update"] == 5.0
    assert abs(d["rest_busy_s_per_call"] - 400e-6) < 1e-12
    assert d["ops"] == [{"name": "gemm", "count": 1.0, "us": 3.0}, {"name": "roll", "count": 0.0, "us": 0.0}]
    with pytest.raises(ValueError, match="more updates"):
        per_update(large, small)
    with pytest.raises(ValueError, match="differ in n"):
        per_update(small, {**large, "n": 16})
