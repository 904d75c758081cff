"""benchmarks.hlo_census: on a made-up HLO module, known counts; on a real compiled scan, the loop
with the scan's trip count and a body whose count moves with what the body does."""

import jax
import jax.numpy as jnp

from benchmarks.hlo_census import census, longest_chain, parse_hlo, summarise

TEXT = """HloModule m

FileNames
1 "/x/gpim_jax/sac.py"

FunctionNames
1 "update"

FileLocations
1 {file_name_id=1 function_name_id=1 line=42 end_line=42 column=1 end_column=2}

StackFrames
1 {file_location_id=1 parent_frame_id=0}

%fused_slice (p: f32[8]) -> f32[4] {
  %p = f32[8]{0} parameter(0)
  ROOT %s = f32[4]{0} slice(%p), slice={[0:4]}
}

%fused_add (a: f32[4]) -> f32[4] {
  %a = f32[4]{0} parameter(0)
  ROOT %b = f32[4]{0} add(%a, %a)
}

%body (t: (s32[], f32[8])) -> (s32[], f32[8]) {
  %t = (s32[], f32[8]{0}) parameter(0)
  %i = s32[] get-tuple-element(%t), index=0
  %x = f32[8]{0} get-tuple-element(%t), index=1
  %sl = f32[4]{0} fusion(%x), kind=kLoop, calls=%fused_slice, metadata={op_name="a" stack_frame_id=1}
  %ad = f32[4]{0} fusion(%sl), kind=kLoop, calls=%fused_add
  %cp = f32[8]{0} copy(%x)
  %g = f32[8]{0} custom-call(%cp), custom_call_target="__cublas$gemm"
  ROOT %r = (s32[], f32[8]{0}) tuple(%i, %g)
}

%cond (t: (s32[], f32[8])) -> pred[] {
  %t = (s32[], f32[8]{0}) parameter(0)
  ROOT %c = pred[] constant(true)
}

ENTRY %main (x: f32[8]) -> f32[8] {
  %x = f32[8]{0} parameter(0)
  %z = s32[] constant(0)
  %t = (s32[], f32[8]{0}) tuple(%z, %x)
  %w = (s32[], f32[8]{0}) while(%t), condition=%cond, body=%body, backend_config={"known_trip_count":{"n":"7"}}
  ROOT %o = f32[8]{0} get-tuple-element(%w), index=1
}
"""


def test_census_of_a_made_up_module():
    mod = parse_hlo(TEXT)
    assert mod["entry"] == "main" and set(mod["comps"]) >= {"body", "cond", "main", "fused_slice"}
    c = census(mod, "body")
    assert c["ops"] == 4  # parameters, tuples, get-tuple-elements are free
    assert c["by_kind"] == {"slice fusion": 1, "fusion kLoop": 1, "copy": 1, "custom-call __cublas$gemm": 1}
    moves = {m["kind"]: m for m in c["moves"]}
    assert moves["slice fusion"]["source"] == "sac.py:42 (update)" and moves["slice fusion"]["shape"] == "f32[4]"
    s = summarise(TEXT, update_trips=7)
    assert len(s["loops"]) == 1 and s["update_loop"]["trip_count"] == 7 and s["update_loop"]["ops"] == 4
    assert summarise(TEXT, update_trips=8)["update_loop"] is None
    listed = summarise(TEXT, update_trips=7, listing=True)["update_loop"]["listing"]
    assert [(o["name"], o["kind"]) for o in listed] == [("sl", "slice fusion"), ("ad", "fusion kLoop"), ("cp", "copy"),
                                                        ("g", "custom-call __cublas$gemm")]
    assert "listing" not in s["update_loop"]
    # depth: x → sl → ad and x → cp → g are two independent chains of 2; made one chain, 4
    assert c["depth"] == 2
    chained = TEXT.replace("%cp = f32[8]{0} copy(%x)", "%cp = f32[8]{0} copy(%ad)")
    assert census(parse_hlo(chained), "body")["depth"] == 4
    assert longest_chain(parse_hlo(chained), "body") == ["sl", "ad", "cp", "g"]
    assert [o["name"] for o in census(parse_hlo(chained), "body")["chain"]] == ["sl", "ad", "cp", "g"]
    assert census(parse_hlo(chained), "body")["chain"][0]["source"] == "sac.py:42 (update)"


def _loop_ops(extra: bool) -> int:
    def f(x):
        def body(c, _):
            y = jnp.sin(c @ c)
            if extra:
                y = jnp.cumsum(y, axis=0) @ c  # more work: more kernels in the body
            return y, None

        return jax.lax.scan(body, x, None, length=13)[0]

    text = jax.jit(f).lower(jnp.ones((16, 16))).compile().as_text()
    loop = summarise(text, update_trips=13)["update_loop"]
    assert loop is not None and loop["trip_count"] == 13
    return loop["ops"]


def test_census_of_a_compiled_scan():
    small, big = _loop_ops(False), _loop_ops(True)
    assert 1 <= small < big
