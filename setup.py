"""ament_python setup for topomap_ros."""
from glob import glob

from setuptools import find_packages, setup

package_name = 'topomap_ros'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'test.*', 'bench']),
    # py.typed: the package ships its type hints (PEP 561)
    package_data={'topomap_ros': ['py.typed'], 'topomap_ros.core': ['data/*', 'data/*/*']},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml', 'LICENSE']),
        ('share/' + package_name + '/config', glob('config/*.yaml') + glob('config/*.xml')),
        ('share/' + package_name + '/launch', glob('launch/*.py')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='topomap_ros maintainers',
    maintainer_email='topomap-ros@example.org',
    description='Topological map induction from aliased place observations using n-gram neighbourhoods.',
    license='BSD-3-Clause',
    extras_require={'test': ['pytest']},
    entry_points={
        'console_scripts': [
            'topomap = topomap_ros.cli:main',
            'mapper = topomap_ros.nodes.entry:mapper',
            'place_detector = topomap_ros.nodes.entry:place_detector',
            'traversal = topomap_ros.nodes.entry:traversal',
            'demo_client = topomap_ros.nodes.entry:demo_client',
        ],
    },
)
