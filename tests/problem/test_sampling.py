"""The random streams of a seed: one id each, independent draws, an unknown id refused."""

import numpy as np
import pytest
import torch

from mammrl.envs import Stream, stream_generator


def test_every_stream_has_its_own_id_and_draws():
    assert [int(s) for s in Stream] == list(range(10))  # part of what a seed reproduces
    names = ["TRAIN", "EVAL", "HER", "PRM", "DEMO", "LAYOUT", "PLAN", "SHIFT", "VALID", "VALID_LAYOUT"]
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
        match=r"stream 10 is unknown; expected one of "
        r"\['TRAIN', 'EVAL', 'HER', 'PRM', 'DEMO', 'LAYOUT', 'PLAN', 'SHIFT', 'VALID', 'VALID_LAYOUT'\]",
    ):
        stream_generator(0, 10)
