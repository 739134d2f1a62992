"""The random streams of a seed: one id each, independent draws, an unknown id refused."""

import numpy as np
import pytest
import torch

from mammrl.envs import Stream, stream_generator


def test_every_stream_has_its_own_id_and_draws():
    assert [int(s) for s in Stream] == list(range(11))  # part of what a seed reproduces
    names = ["TRAIN", "EVAL", "HER", "PRM", "DEMO", "LAYOUT", "PLAN", "SHIFT", "VALID", "VALID_LAYOUT"]
    names.append("DEMO_LAYOUT")
    assert [s.name for s in Stream] == names
    draws = [torch.rand(8, generator=stream_generator(7, s)) for s in Stream]
    for i in range(len(draws)):
        for j in range(i):
            assert not torch.equal(draws[i], draws[j]), (Stream(i), Stream(j))


def test_stream_generator_is_the_seed_sequence_of_seed_and_stream():
    state = np.random.SeedSequence([7, 2]).generate_state(2, dtype=np.uint32)
    expected = torch.Generator().manual_seed(int(state[0]) << 32 | int(state[1]))
    torch.testing.assert_close(
        torch.rand(5, generator=stream_generator(7, Stream.HER)), torch.rand(5, generator=expected)
    )


def test_unknown_stream_is_an_error():
    with pytest.raises(
        ValueError,
        match=r"stream 11 is unknown; expected one of "
        r"\['TRAIN', 'EVAL', 'HER', 'PRM', 'DEMO', 'LAYOUT', 'PLAN', 'SHIFT', 'VALID', 'VALID_LAYOUT', "
        r"'DEMO_LAYOUT'\]",
    ):
        stream_generator(0, 11)


def test_rows_that_keep_drawing_draw_many_candidates_a_round(monkeypatch):
    """Past _PATIENT rounds a row draws several candidates a round and keeps its first valid
    one: still valid configurations, the same for the same stream, and as spread as before."""
    import mammrl.problem.sampling as sampling
    from mammrl.scene import load_scene

    scene = load_scene("triple_arm")
    monkeypatch.setattr(sampling, "_PATIENT", 0)
    a = sampling.sample_valid(scene, 400, stream_generator(3, Stream.EVAL))
    b = sampling.sample_valid(scene, 400, stream_generator(3, Stream.EVAL))
    assert torch.equal(a, b) and bool(scene.is_valid(a).all())
    monkeypatch.setattr(sampling, "_PATIENT", 10**6)
    c = sampling.sample_valid(scene, 400, stream_generator(3, Stream.EVAL))
    assert not torch.equal(a, c)  # other draws ...
    torch.testing.assert_close(a.mean(0), c.mean(0), atol=0.15, rtol=0)  # ... of the same distribution
    torch.testing.assert_close(a.std(0), c.std(0), atol=0.12, rtol=0)
