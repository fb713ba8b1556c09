# Parameters of the `traversal` node (simulated robot in Wean Hall or an environment
# file, or bag replay).
# Load with:  traversal --ros-args --params-file config/traversal.yaml
# Live (`ros2 param set` applies at once): rate, start_delay, exit_when_done, drain_time,
# ack_timeout.
# The others are read at start-up; changing them at runtime is rejected (restart the node).
/**:
  ros__parameters:
    mode: sensors              # sensors | fingerprints | bag
    seed: 1                    # random seed of walk and sampling; -1 = fresh entropy
    length: 100                # number of place visits
    start: -1                  # start place: its id, 0..10 (an environment file with ids
                               #   not all integers: its index in the node order),
                               #   -1 = random
    rate: 20.0                 # Hz: scans (sensors) or fingerprints (fingerprints mode)
    scans_between_places: 3    # corridor scans (two equidistant walls) before each visit
    scans_at_place: 2          # meet-point scans per visit (the panorama comes with the first)
    kind: ""                   # fingerprints mode: "" = the environment's (sonar_radius
                               #   in Wean Hall, an environment file's own kind) |
                               #   sonar_radius | rgb_hist_5x5x5 |
                               #   sonar_radius+rgb_hist_5x5x5 (or sonar | colour | both),
                               #   rgb_chroma_5x5x5 | sonar_radius+rgb_chroma_5x5x5
    environment: ""            # sensors / fingerprints mode: an environment file (README,
                               #   "File formats") to walk; "" = the embedded Wean Hall.
                               #   sensors mode: its sonar radii only, no panoramas (the
                               #   place detector must use kind sonar)
    bag_path: ""               # bag mode: rosbag2 directory or .db3 / .mcap file
    playback_rate: 1.0         # bag mode: speed factor, 0.0 = as fast as possible
    ack_timeout: 10.0          # s a reliable reader may take to acknowledge what waits for
                               #   it (a QoS depth of messages) before the walk or the
                               #   replay goes on without it
    wait_for_subscribers: true # wait for a subscriber of sonar/scan or place_fingerprint
    # and of these topics too: in sensors mode the mapper, behind the place detector, is
    # up before the first visit (the detector holds fingerprints until it has matched too);
    # "" = the main output only
    wait_for_topics: "place_fingerprint"
    start_delay: 0.5           # s after the first subscriber appears
    exit_when_done: false      # exit 0 after the last visit
    drain_time: 1.0            # s to wait before exiting when done
    # reliable: a lossless simulated stream, and it also serves best-effort subscribers
    sensor_qos: reliable       # reliable | sensor_data (the node's default)
    beams: 72                  # sonar ring beams over 360 deg
    range_noise: 0.003         # m, std. dev. of the simulated range noise (<= 0.04); the
                               #   detector's tolerance must be >= 5x this
    corridor_half_width: 1.0   # m, mean distance to the corridor walls
    range_max: 10.0            # m, sonar range_max
    image_encoding: rgb8       # rgb8 | bgr8
    image_transport: raw       # raw (camera/panorama) | compressed (PNG on
                               #   camera/panorama/compressed; the detector's must match)
    frame_id: base_link
