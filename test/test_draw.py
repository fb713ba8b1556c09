"""Tests of the PNG picture of a map (topomap_ros.draw)."""

import os
import stat

import networkx as nx
import numpy as np
import pytest

pytest.importorskip('visualization_msgs')   # label summaries come from the marker module

from topomap_ros.core.errors import InputError  # noqa: E402
from topomap_ros.draw import draw_map  # noqa: E402

PNG_MAGIC = b'\x89PNG\r\n\x1a\n'


def _cycle(labels):
    G = nx.cycle_graph(len(labels))
    nx.set_node_attributes(G, dict(enumerate(labels)), 'label')
    return G


def test_draw_map_writes_a_png_in_a_new_folder(tmp_path):
    path = tmp_path / 'new' / 'sub' / 'map.png'
    assert draw_map(_cycle('ABCA'), path, current_place=2) == path
    assert path.read_bytes()[:8] == PNG_MAGIC


def test_draw_map_with_fingerprints_ground_truth_and_a_current_place_not_in_the_map(tmp_path):
    # sonar radii and colour histograms as labels; a current place the map does not have
    # (a vertex merged away) is not ringed rather than an error
    hist = np.full(125, 1 / 125)
    G = _cycle([np.array([1.5]), np.array([2.5]), hist])
    path = tmp_path / 'map.png'
    draw_map(G, path, current_place=7, ground_truth=_cycle('ABCD'), title='t')
    assert path.read_bytes()[:8] == PNG_MAGIC


def test_draw_map_writes_through_a_link_and_refuses_a_fifo(tmp_path):
    # was: the link was replaced by the picture, and so was the FIFO
    target = tmp_path / 'pictures' / 'map.png'
    target.parent.mkdir()
    target.write_bytes(b'old')
    link = tmp_path / 'map.png'
    link.symlink_to('pictures/map.png')
    draw_map(_cycle('AB'), link)
    assert link.is_symlink() and target.read_bytes()[:8] == PNG_MAGIC
    fifo = tmp_path / 'fifo.png'
    os.mkfifo(fifo)
    with pytest.raises(InputError, match='is a FIFO'):
        draw_map(_cycle('AB'), fifo)
    assert stat.S_ISFIFO(os.lstat(fifo).st_mode)
