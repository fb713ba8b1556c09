"""The README demo on a real ROS 2 install: traversal -> place_detector -> mapper -> client.

    ros2 launch topomap_ros demo.launch.py [seed:=1] [length:=300] [kind:=both]
                                           [colour_histogram:=rgb] [out:=out/demo_map.png]
                                           [environment:=my_floor.json kind:=sonar]

What ``python -m topomap_ros.demo`` does without ``launch`` in the pip route: the three
nodes, each with its ``config/*.yaml`` from the package share directory plus the launch
arguments, walk ``length`` visits through the embedded Wean Hall database (``traversal``
in ``sensors`` mode: sonar scans and panoramas; the place detector makes fingerprints of
kind ``kind``, their colour part the RGB histogram or, with
``colour_histogram:=chromaticity``, the chromaticity histogram: kind ``rgb_chroma_5x5x5``
or ``sonar_radius+rgb_chroma_5x5x5``), and ``demo_client`` waits for the end of the walk,
subscribes to ``/topological_map`` as any client would (reliable + transient local), calls the
mapper's ``~/reinduce`` and prints the final map, whether it is isomorphic to the visited
part of the ground truth and the partition accuracy, and writes a PNG picture to ``out``
(relative to the directory ``ros2 launch`` runs in). When the client exits, the launch
shuts the nodes down (the client's exit code, shown in the launch log, is 0 with a map, 1
without one in time, 2 for bad arguments, 130 when the launch was stopped before it had
one). The map can also be watched in RViz
(MarkerArray ``/topological_map/markers``, frame ``map``).

``environment:=FILE`` walks an environment file (README "Environment files") instead of
Wean Hall: the traversal's ``environment`` parameter and the client's ground truth. The
traversal then simulates the file's sonar radii and no panoramas, so give ``kind:=sonar``
too (a detector with colour waits for panoramas that never come, and the client times
out); a file the traversal cannot use ends it at start-up (exit 2 in the launch log), and
one the client cannot read ends the launch.
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, EmitEvent, RegisterEventHandler
from launch.event_handlers import OnProcessExit
from launch.events import Shutdown
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue


def generate_launch_description() -> LaunchDescription:
    """The three nodes and the client; the client's exit ends the launch."""
    config = os.path.join(get_package_share_directory('topomap_ros'), 'config')
    seed = LaunchConfiguration('seed')
    length = LaunchConfiguration('length')
    kind = LaunchConfiguration('kind')
    colour_histogram = LaunchConfiguration('colour_histogram')
    out = LaunchConfiguration('out')
    image_transport = LaunchConfiguration('image_transport')
    environment = LaunchConfiguration('environment')
    client = Node(
        package='topomap_ros',
        executable='demo_client',
        name='demo_client',
        output='screen',
        # its own options: launch puts them before the --ros-args it appends; no
        # --kind: the title names the map's kind (a chromaticity kind is none of
        # sonar, colour, both)
        # one word, never an empty one ('' is Wean Hall): a list of substitutions is
        # joined into one argument
        arguments=['--seed', seed, '--length', length, '--out', out,
                   ['--environment=', environment]],
    )
    return LaunchDescription([
        DeclareLaunchArgument('seed', default_value='1',
                              description='seed of the random walk and the sampling'),
        DeclareLaunchArgument('length', default_value='300',
                              description='number of place visits'),
        DeclareLaunchArgument('kind', default_value='both',
                              choices=['sonar', 'colour', 'both'],
                              description='fingerprint of the place detector: sonar radius, '
                                          'colour histogram or both'),
        DeclareLaunchArgument('colour_histogram', default_value='rgb',
                              choices=['rgb', 'chromaticity'],
                              description='colour histogram of the place detector: rgb '
                                          '(rgb_hist_5x5x5) or chromaticity '
                                          '(rgb_chroma_5x5x5, not moved by the exposure); '
                                          'no effect with kind sonar'),
        DeclareLaunchArgument('out', default_value='out/demo_map.png',
                              description='PNG picture of the map next to the ground truth'),
        DeclareLaunchArgument('image_transport', default_value='raw',
                              choices=['raw', 'compressed'],
                              description='panoramas on camera/panorama (raw) or as PNG on '
                                          'camera/panorama/compressed (compressed)'),
        DeclareLaunchArgument('environment', default_value='',
                              description='environment file to walk instead of the embedded '
                                          'Wean Hall database (sonar only: with kind:=sonar)'),
        Node(
            package='topomap_ros',
            executable='mapper',
            name='mapper',
            output='screen',
            parameters=[os.path.join(config, 'mapper.yaml'),
                        # as the demo: no automatic re-induction, the client's ~/reinduce
                        # makes the final map; frequent reports let the client see the end
                        {'reinduce_idle': 0.0, 'reinduce_every': 0,
                         'diagnostics_period': 0.2}],
        ),
        Node(
            package='topomap_ros',
            executable='place_detector',
            name='place_detector',
            output='screen',
            parameters=[os.path.join(config, 'place_detector.yaml'),
                        {'kind': ParameterValue(kind, value_type=str),
                         'colour_histogram': ParameterValue(colour_histogram,
                                                            value_type=str),
                         'image_transport': ParameterValue(image_transport, value_type=str)}],
        ),
        Node(
            package='topomap_ros',
            executable='traversal',
            name='traversal',
            output='screen',
            parameters=[os.path.join(config, 'traversal.yaml'),
                        {'mode': 'sensors',
                         'environment': ParameterValue(environment, value_type=str),
                         'seed': ParameterValue(seed, value_type=int),
                         'length': ParameterValue(length, value_type=int),
                         'image_transport': ParameterValue(image_transport, value_type=str),
                         # the demo's speed: 200 scans/s, 40 visits/s
                         'rate': 200.0,
                         # all nodes start at once: the config's wait_for_topics holds
                         # the walk until the mapper subscribes too; then a margin for
                         # the detector to match it
                         'start_delay': 1.0,
                         # stays up after the walk: its transient-local ground truth
                         # reaches the client whenever that joins
                         'exit_when_done': False}],
        ),
        client,
        RegisterEventHandler(OnProcessExit(
            target_action=client,
            on_exit=[EmitEvent(event=Shutdown(reason='demo_client finished'))])),
    ])
