# Parameters of the `place_detector` node (meet points -> one fingerprint per place visit).
# Load with:  place_detector --ros-args --params-file config/place_detector.yaml
# Live (`ros2 param set` applies at once): tolerance, min_range, min_directions, min_separation_deg,
# image_timeout, image_max_dt, image_width/height, exposure_compensation. The others are
# read at start-up; changing them at runtime is rejected (restart the node).
/**:
  ros__parameters:
    kind: sonar                # sonar (sonar_radius) | colour (rgb_hist_5x5x5) |
                               #   both (sonar_radius+rgb_hist_5x5x5)
    tolerance: 0.08            # m, nearest obstacles within this of the minimum range;
                               #   >= 5x the range noise (0.08 m: noise <= 0.016 m)
    min_range: 0.0             # m, returns nearer than this are ignored (the robot's own
                               #   frame seen by the scanner); 0 = only the scan's range_min
    min_directions: 3          # distinct nearest obstacles of a meet point
    min_separation_deg: 20.0   # deg, closer clusters of near beams are one obstacle
    enter_after: 1             # meet-point scans that start a visit
    exit_after: 2              # non-meet scans that end a visit
    image_timeout: 1.0         # s a visit waits for its panorama, then it is dropped
    image_max_dt: 0.1          # s, max. |image stamp - scan stamp| to pair them
    image_buffer: 500          # most panoramas kept (memory cap, ~49 MB of 512x64 rgb8);
                               #   ones no visit can pair any more leave at once
    image_buffer_mb: 256       # most megabytes of panoramas kept (the other memory cap)
    hold_unmatched: 1000       # fingerprints held until place_fingerprint has a subscriber; 0 = none
    image_width: 0             # required width [px], 0 = any width (each checked on its own)
    image_height: 0            # required height [px], 0 = any height
    bins: 5                    # histogram bins per channel
    exposure_compensation: true
    colour_histogram: rgb      # rgb (rgb_hist_5x5x5) | chromaticity (rgb_chroma_5x5x5:
                               #   R, G, B / their sum, not moved by exposure; no compensation)
    # reliable: the simulated traversal is lossless; real best-effort drivers: sensor_data
    sensor_qos: reliable       # reliable | sensor_data (the node's default)
    image_transport: raw       # raw (camera/panorama, sensor_msgs/Image) | compressed
                               #   (camera/panorama/compressed, JPEG/PNG CompressedImage)
