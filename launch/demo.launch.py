"""The demo on a real ROS 2 install: traversal -> place_detector -> mapper.

    ros2 launch topomap_ros demo.launch.py [seed:=1] [length:=100] [kind:=sonar]

The same three nodes as ``python -m topomap_ros.demo`` (which runs them without ``launch``
in the pip route), each with its ``config/*.yaml`` from the package share directory plus
the launch arguments. Watch the result with ``ros2 topic echo /topological_map`` (the map
is latched: transient local) or in RViz (MarkerArray ``/topological_map/markers``, frame
``map``). The traversal stops after ``length`` visits; the mapper and the detector keep
running until Ctrl-C.
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue


def generate_launch_description():
    config = os.path.join(get_package_share_directory('topomap_ros'), 'config')
    seed = LaunchConfiguration('seed')
    length = LaunchConfiguration('length')
    kind = LaunchConfiguration('kind')
    return LaunchDescription([
        DeclareLaunchArgument('seed', default_value='1',
                              description='seed of the random walk and the sampling'),
        DeclareLaunchArgument('length', default_value='100',
                              description='number of place visits'),
        DeclareLaunchArgument('kind', default_value='sonar',
                              description='fingerprint of the place detector: '
                                          'sonar | colour | both'),
        Node(
            package='topomap_ros',
            executable='mapper',
            name='mapper',
            output='screen',
            parameters=[os.path.join(config, 'mapper.yaml')],
        ),
        Node(
            package='topomap_ros',
            executable='place_detector',
            name='place_detector',
            output='screen',
            parameters=[os.path.join(config, 'place_detector.yaml'),
                        {'kind': ParameterValue(kind, value_type=str)}],
        ),
        Node(
            package='topomap_ros',
            executable='traversal',
            name='traversal',
            output='screen',
            parameters=[os.path.join(config, 'traversal.yaml'),
                        {'mode': 'sensors',
                         'seed': ParameterValue(seed, value_type=int),
                         'length': ParameterValue(length, value_type=int),
                         'start_delay': 2.0}],
        ),
    ])
