"""
Fuzzing (issue 9): truncated, bit-flipped and spliced MCAP files into every bag reader.

The readers are :class:`BagReader` (open, every message, ``sea_bag info``'s summary),
:func:`recover` and the report loader ``load_recorded_run``. Whatever the damage, each either
works or raises one of the documented types (:data:`~sea_adrc_ros.core.errors.USER_ERRORS`);
and whatever ``recover`` writes is a complete bag that reads back in full.
"""
import os
import tempfile

from _bad_input_helpers import write_float64_bag, write_json_bag, write_run_bag
from _fuzz_settings import fuzz_settings
from hypothesis import given, strategies as st
import pytest
from sea_adrc_ros.bag.cli import format_info, info_dict
from sea_adrc_ros.bag.reader import BagReader, recover
from sea_adrc_ros.core.errors import USER_ERRORS


@pytest.fixture(scope='module')
def originals(tmp_path_factory):
    """Return the undamaged bags as bytes: zstd and lz4 runs, an uncompressed one, JSON."""
    folder = tmp_path_factory.mktemp('originals')
    paths = [write_run_bag(folder / 'run_zstd.mcap'),
             write_run_bag(folder / 'run_lz4.mcap', compression='lz4', n=30),
             write_float64_bag(folder / 'plain.mcap', n=200, compression='none'),
             write_json_bag(folder / 'foreign.mcap', n=20)]
    return [open(p, 'rb').read() for p in paths]


def read_everything(path, folder):
    """Open, summarise, read and recover ``path``; only documented errors may escape."""
    try:
        reader = BagReader(path)
        format_info(info_dict(reader))
        count = sum(1 for _ in reader.messages())
        assert count <= reader.message_count or not reader.complete
    except USER_ERRORS:
        pass
    out = os.path.join(folder, 'recovered.mcap')
    try:
        _, writer = recover(path, out, overwrite=True)
    except USER_ERRORS:
        assert not [f for f in os.listdir(folder) if f.endswith('.partial')]
        return
    fixed = BagReader(out)   # recover's output is always a complete, readable bag
    assert fixed.complete and fixed.message_count == writer.message_count
    assert sum(1 for _ in fixed.messages()) == writer.message_count


def damaged(data, draw):
    """Draw one damage of ``data``: a cut, flipped bits, or a splice with itself."""
    kind = draw(st.sampled_from(['truncate', 'flip', 'splice', 'overwrite']))
    if kind == 'truncate':
        return data[:draw(st.integers(0, len(data)))]
    if kind == 'flip':
        out = bytearray(data)
        for position in draw(st.lists(st.integers(0, len(data) - 1), min_size=1, max_size=8)):
            out[position] ^= 1 << draw(st.integers(0, 7))
        return bytes(out)
    if kind == 'splice':
        a, b = sorted(draw(st.lists(st.integers(0, len(data)), min_size=2, max_size=2)))
        c = draw(st.integers(0, len(data)))
        return data[:a] + data[c:] + data[a:b]
    start = draw(st.integers(0, len(data) - 1))
    return data[:start] + draw(st.binary(min_size=1, max_size=64)) + data[start + 64:]


@fuzz_settings(60)
@given(st.data())
def test_damaged_bags_read_or_fail_with_a_documented_error(originals, data):
    original = data.draw(st.sampled_from(originals))
    content = damaged(original, data.draw)
    with tempfile.TemporaryDirectory() as folder:
        path = os.path.join(folder, 'damaged.mcap')
        with open(path, 'wb') as stream:
            stream.write(content)
        read_everything(path, folder)


@fuzz_settings(25)
@given(st.data())
def test_two_bags_spliced_together(originals, data):
    first, second = data.draw(st.permutations(originals))[:2]
    cut_a = data.draw(st.integers(0, len(first)))
    cut_b = data.draw(st.integers(0, len(second)))
    with tempfile.TemporaryDirectory() as folder:
        path = os.path.join(folder, 'spliced.mcap')
        with open(path, 'wb') as stream:
            stream.write(first[:cut_a] + second[cut_b:])
        read_everything(path, folder)


@fuzz_settings(25)
@given(st.binary(max_size=300))
def test_random_bytes_after_the_magic(payload):
    with tempfile.TemporaryDirectory() as folder:
        path = os.path.join(folder, 'random.mcap')
        with open(path, 'wb') as stream:
            stream.write(b'\x89MCAP0\r\n' + payload)
        read_everything(path, folder)


@fuzz_settings(40)
@given(st.data())
def test_the_report_loader_on_damaged_runs(originals, data):
    from sea_adrc_ros.tools.bag_records import load_recorded_run
    content = damaged(data.draw(st.sampled_from(originals[:2])), data.draw)
    with tempfile.TemporaryDirectory() as folder:
        path = os.path.join(folder, 'run.mcap')
        with open(path, 'wb') as stream:
            stream.write(content)
        try:
            load_recorded_run(path)
        except USER_ERRORS:
            pass
