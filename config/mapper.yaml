# Parameters of the `mapper` node (place fingerprints -> topological map).
# Load with:  mapper --ros-args --params-file config/mapper.yaml
# "next reset": read when the filter is built (start-up, ~/reset, a re-induction);
# "next reinduce": read by a re-induction (~/reinduce or an automatic one) alone;
# "live": also applied to the running filter at once; "start-up": a change is
# refused (restart the node); everything else applies at once.
/**:
  ros__parameters:
    n: 5                       # gram length, odd, 1..99 (paper: 5-consistency)  [next reset]
    particles: 10              # particles N, 1..10000 (paper: 10)           [next reset]
    psi: 0.0                   # prior of a new vertex, Eq. 9, (0, 1]; 0 = kind default [live]
    sigma_l: 0.0               # label std. dev. of Eq. 10, in typical within-place spreads; 0 = kind default [live]
    sigma_c: 0.0               # consistency std. dev. of Eq. 10; 0 = not weighted [next reset]
    gram_weight: -1.0          # unseen-gram term of ~/reinduce's refinement, nats; -1 = kind default [next reset]
    whiten_labels: -1          # rounds of ~/reinduce's hard-EM label metric, 0..10; 0 = off, -1 = kind default (1 colour/fused) [next reinduce]
    seed: 0                    # filter seed, -1 = fresh entropy             [next reset]
    kind: ""                   # "" = from the first fingerprint; sonar_radius | rgb_hist_5x5x5 |
                               #   sonar_radius+rgb_hist_5x5x5 (or sonar | colour | both),
                               #   rgb_chroma_5x5x5 | sonar_radius+rgb_chroma_5x5x5 [next reset]
    initial_map: ""            # map JSON to start from, "" = empty          [next reset]
    map_path: topological_map.json   # ~/save_map target (+ .graphml with the same stem);
                               #   relative: the node's working directory; ~ = home;
                               #   missing folders are made (a file in their place: refused)
    save_on_shutdown: false    # save to map_path on SIGINT / SIGTERM
    publish_markers: true      # topological_map/markers (MarkerArray)
    frame_id: map              # frame of the markers
    reinduce_idle: 2.0         # s without a fingerprint, then re-induce as ~/reinduce does; 0 = never
    reinduce_every: 50         # also re-induce whenever the history grew by this many; 0 = only when idle
    reinduce_max_history: 2000 # longest history re-induced automatically (longer: ~/reinduce only)
    publish_period: 0.25       # s, longest gap between map publications while catching up
    queue_depth: 0             # place_fingerprint depth: 0 = keep all, else >= 100 [start-up]
    diagnostics_period: 1.0    # s between /diagnostics reports              [start-up]
