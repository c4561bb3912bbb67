"""ament_python package skate_ros (also pip-installable; ./skate does that into .venv)."""
from glob import glob

from setuptools import find_packages, setup

package_name = 'skate_ros'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'test.*']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', glob('config/*.yaml')),
    ],
    # Runtime dependencies from PyPI, unpinned (requirements.txt pins them). rclpy and the
    # message packages come from the ROS 2 distribution (a sourced workspace, rosdep, or the
    # PyPI wheels in requirements-kilted.txt / requirements-jazzy.txt), so they are not here:
    # the core, the formats, the NatNet codec and most subcommands run without them.
    install_requires=[
        'numpy', 'scipy', 'filterpy', 'sympy', 'mcap', 'rosbags', 'ezc3d', 'PyYAML',
        'matplotlib', 'qtm-rt', 'numba', 'pyserial', 'cobs',
    ],
    python_requires='>=3.10',
    zip_safe=True,
    maintainer='skate_ros developers',
    maintainer_email='skate_ros@example.org',
    description='Real-time estimation on a caster board, with a speed-wobble warning monitor.',
    license='Apache-2.0',
    extras_require={
        # the independent MuJoCo board (`skate-ros mujoco-session`, its tests)
        'mujoco': ['mujoco'],
        # `skate-ros archive`: many sessions on a Dask cluster into one Parquet table
        'archive': ['distributed', 'pyarrow'],
        # `skate-ros view`: Rerun (its pins, with the tests' reader, in requirements-view.txt)
        'view': ['rerun-sdk'],
        'test': ['pytest', 'pytest-timeout', 'pytest-xdist', 'execnet', 'natnet',
                 'mcap-ros2-support', 'colcon-core', 'colcon-ros', 'hypothesis'],
    },
    entry_points={
        'console_scripts': [
            'skate-ros = skate_ros.cli.main:main',
            'mocap_bridge = skate_ros.nodes.mocap_bridge:main',
            'estimator = skate_ros.nodes.estimator:main',
            'wobble_monitor = skate_ros.nodes.wobble_monitor:main',
            'recorder = skate_ros.nodes.recorder:main',
            'player = skate_ros.nodes.player:main',
            'natnet_server = skate_ros.natnet.server:main',
            'wearable_example = skate_ros.nodes.wearable_example:main',
            'wearable_link = skate_ros.nodes.wearable_link:main',
        ],
    },
)
