"""``bag synth --environment FILE``: a bag of a walk on an environment file, with its
recordings, numbered and walked as the traversal node numbers and walks it."""

import json

import numpy as np
import pytest

pytest.importorskip('rclpy')


from topomap_ros import bag  # noqa: E402
from topomap_ros.core import wean_hall  # noqa: E402
from topomap_ros.core.errors import InputError  # noqa: E402
from topomap_ros.core.recorded import read_environment  # noqa: E402
from topomap_ros.nodes import conversions as conv  # noqa: E402
from test_bag import _contents  # noqa: E402
from test_traversal import col  # noqa: E402,F401  (the fixture)

# five places: a ring with a chord; radii far apart between places, so a radius tells
# its place; 'lab' and 'stairs' have one recording, the others several
TEXT_IDS = ['hall', 'lab', 'door', 'stairs', 'kitchen']
EDGES = [(0, 1), (1, 2), (2, 3), (3, 4), (4, 0), (1, 3)]
RADII = [[1.1, 1.15, 1.2], [1.6], [2.1, 2.2, 2.25], [2.8], [3.3, 3.4]]


def _hist(i):
    h = np.zeros(125)
    h[i] = 1.0
    return h.tolist()


def _file(tmp_path, ids=TEXT_IDS, kind='sonar_radius', name='floor.json'):
    if kind == 'sonar_radius':
        recs = {str(ids[k]): [[r] for r in rs] for k, rs in enumerate(RADII)}
    else:                                       # each radius with a histogram of its own
        recs = {str(ids[k]): [[r] + _hist(10 * k + j) for j, r in enumerate(rs)]
                for k, rs in enumerate(RADII)}
    doc = {'nodes': [{'id': v, 'label': f'P{v}'} for v in ids],
           'edges': [{'source': ids[a], 'target': ids[b]} for a, b in EDGES],
           'kind': kind, 'recordings': recs}
    path = tmp_path / name
    path.write_text(json.dumps(doc))
    return path


@pytest.mark.parametrize('ids', [TEXT_IDS, [20, 21, 22, 23, 24]])
@pytest.mark.parametrize('kind', ['sonar_radius', 'sonar_radius+rgb_hist_5x5x5'])
def test_synth_on_a_file_walks_its_graph_with_its_recordings(tmp_path, ids, kind):
    # before: synth_bag knew Wean Hall only (no environment argument)
    path = _file(tmp_path, ids, kind)
    env = read_environment(path)
    rows = bag.synth_bag(tmp_path / 'b', length=60, seed=5, environment=str(path))
    places, fps = _contents(tmp_path / 'b')
    assert places == rows[:, 0].tolist() and len(places) == 60
    # true_place numbers the places as the traversal does: ids, or indices for text ids
    walked = list(places) if ids[0] == 20 else [ids[p] for p in places]
    assert all(p in ids for p in walked)
    G = env.graph
    assert all(G.has_edge(a, b) for a, b in zip(walked, walked[1:])), walked
    assert len(set(walked)) == 5                # 60 steps on 5 places reach them all
    db = env.database()
    for place, (k, fp) in zip(walked, fps):
        assert k == kind                        # the file's kind, without --kind
        assert np.min(np.abs(db[place] - fp).max(axis=1)) < 1e-6    # one of its rows


@pytest.mark.parametrize('environment', [None, 'file'])
def test_a_seed_gives_the_traversals_walk(tmp_path, environment):
    # the traversal's fingerprints mode walks and samples with fingerprint_walk, seeded
    # with default_rng(seed): the bag of a seed is the traversal's walk of that seed
    path = _file(tmp_path) if environment else None
    env = read_environment(path) if path else wean_hall.environment('sonar_radius')
    for start in (None, 2):
        out = tmp_path / f'b{start}'
        bag.synth_bag(out, length=40, seed=7, start=start,
                      environment=None if path is None else str(path))
        places, fps = _contents(out)
        walk, want = bag.fingerprint_walk(env, 40, None if start is None else
                                          bag.start_place(env, start), np.random.default_rng(7))
        numbers = bag.place_numbers(env.graph.nodes)
        assert places == [numbers[p] for p in walk]
        assert np.allclose([fp for _, fp in fps], want, atol=1e-6)
        if start is not None:
            assert places[0] == 2


def test_start_names_a_place_of_the_file(tmp_path):
    text = _file(tmp_path)
    ints = _file(tmp_path, [20, 21, 22, 23, 24], name='ints.json')
    assert bag.synth_bag(tmp_path / 'a', length=3, seed=1, start=3, environment=text)[0, 0] == 3
    assert bag.synth_bag(tmp_path / 'b', length=3, seed=1, start=22,
                         environment=ints)[0, 0] == 22
    with pytest.raises(InputError, match=r"^start 5 is not a place of floor\.json: 0\.\.4, "
                                         r"its index in the file's node order"):
        bag.synth_bag(tmp_path / 'c', start=5, environment=text)
    with pytest.raises(InputError, match=r'^start 3 is not a place of ints\.json: 20\.\.24'):
        bag.synth_bag(tmp_path / 'c', start=3, environment=ints)
    assert not (tmp_path / 'c').exists()


def _refused(tmp_path, capsys, argv):
    out = tmp_path / 'bag'
    assert bag.main(['synth', '--out', str(out), *argv]) == 2
    o, err = capsys.readouterr()
    assert o == '' and len(err.splitlines()) == 1, err
    assert not out.exists() and [p.name for p in tmp_path.iterdir()
                                 if p.name.startswith('.bag')] == []
    return err.strip()


def test_cli_synth_on_a_file(tmp_path, capsys):
    path = _file(tmp_path, kind='sonar_radius+rgb_hist_5x5x5')
    out = tmp_path / 'cli'
    assert bag.main(['synth', '--out', str(out), '--environment', str(path), '--length',
                     '12', '--seed', '3', '--start', '4', '--storage', 'mcap']) == 0
    assert capsys.readouterr().out == \
        f'wrote 12 fingerprints (sonar_radius+rgb_hist_5x5x5) to {out}\n'
    places, fps = _contents(out)
    assert places[0] == 4 and len(fps) == 12
    # the kind spelled another way is the file's kind
    assert bag.main(['synth', '--out', str(tmp_path / 'k'), '--environment', str(path),
                     '--kind', 'both', '--length', '2']) == 0
    assert 'sonar_radius+rgb_hist_5x5x5' in capsys.readouterr().out


def test_cli_synth_refuses_what_the_file_cannot_give(tmp_path, capsys):
    path = _file(tmp_path)
    bad_json = tmp_path / 'bad.json'
    bad_json.write_text('not json {')
    vectors = tmp_path / 'vec.json'
    vectors.write_text(json.dumps({
        'nodes': [{'id': 0, 'label': 'A'}, {'id': 1, 'label': 'B'}],
        'edges': [{'source': 0, 'target': 1}], 'kind': 'vector',
        'recordings': {'0': [[1.0, 2.0]], '1': [[3.0, 4.0]]}}))
    cases = [
        (['--environment', str(path), '--kind', 'colour'],
         # was 'set kind to': the command line's option is --kind
         f'topomap_ros.bag: error: --kind colour contradicts environment {path}, which '
         f"records sonar_radius: set --kind to sonar_radius or leave it out "
         f"(the file's kind)"),
        (['--environment', str(tmp_path / 'missing.json')],
         f'topomap_ros.bag: error: environment {tmp_path / "missing.json"}: no such file'),
        (['--environment', str(bad_json)],
         f'topomap_ros.bag: error: environment {bad_json}: malformed JSON'),
        (['--environment', str(vectors)],
         f'topomap_ros.bag: error: environment {vectors} records plain vectors (vector_2)'),
        (['--environment', str(path), '--start', '5'],
         'topomap_ros.bag: error: start 5 is not a place of floor.json: 0..4'),
    ]
    for argv, start in cases:
        line = _refused(tmp_path, capsys, argv)
        assert line.startswith(start), line
    # the API says the same
    with pytest.raises(InputError, match=r'^kind rgb_hist_5x5x5 contradicts environment'):
        bag.synth_bag(tmp_path / 'bag', kind='rgb_hist_5x5x5', environment=path)
    assert not (tmp_path / 'bag').exists()


@pytest.mark.ros
def test_the_live_traversal_of_a_seed_is_the_bag_of_that_seed(col, tmp_path):
    # the traversal node itself (real DDS): fingerprints mode on the file, seed 7, start 1
    from test_traversal import _traversal
    path = str(_file(tmp_path, kind='sonar_radius+rgb_hist_5x5x5'))
    length = 30
    tr = _traversal(col, mode='fingerprints', environment=path, length=length, rate=500.0,
                    seed=7, start=1)
    assert col.spin_until(lambda: tr.finished and len(col.fps) == length
                          and len(col.places) == length)
    bag.synth_bag(tmp_path / 'b', length=length, seed=7, start=1, environment=path)
    places, fps = _contents(tmp_path / 'b')
    assert col.places == places
    live = [conv.fingerprint_from_msg(m) for m in col.fps]
    assert [k for k, _ in live] == [k for k, _ in fps]
    assert all(np.array_equal(a, b) for (_, a), (_, b) in zip(live, fps))
