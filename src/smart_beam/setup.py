"""ament_python package of the smart beam ROS 2 nodes."""
import os

from setuptools import find_packages, setup

PACKAGE = 'smart_beam'
# realpath: colcon's symlink install runs this file through a symlink in build/.
HERE = os.path.dirname(os.path.realpath(__file__))
# The ROS parameter file lives in the workspace's config/ beside the core's beam and
# controller files; it is installed into share/ so that an installed workspace finds it.
# setuptools wants a relative source path; relative to the working directory, because
# colcon runs this file from the build directory (where symlink installs resolve it).
PARAMS = os.path.relpath(os.path.join(HERE, '..', '..', 'config', 'smart_beam.yaml'))

data_files = [
    ('share/ament_index/resource_index/packages', ['resource/' + PACKAGE]),
    ('share/' + PACKAGE, ['package.xml']),
]
LAYOUT = os.path.relpath(os.path.join(HERE, '..', '..', 'config', 'foxglove_layout.json'))
if os.path.exists(PARAMS):
    data_files.append(('share/' + PACKAGE + '/config',
                       [PARAMS] + ([LAYOUT] if os.path.exists(LAYOUT) else [])))

setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    package_data={PACKAGE: ['fastdds_loopback_udp.xml']},  # the runs' transport profile
    data_files=data_files,
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='smart_beam maintainers',
    maintainer_email='maintainers@users.noreply.smartbeam.example',
    description='ROS 2 plant, sliding mode controller and logger nodes for the smart beam',
    license='MIT',
    tests_require=['pytest'],
    entry_points={
        'console_scripts': [
            'plant = smart_beam.plant_node:main',
            'controller = smart_beam.controller_node:main',
            'logger = smart_beam.logger_node:main',
            'bringup = smart_beam.bringup:console_main',
            'bench_ros = smart_beam.bench_ros:main',
            'soak = smart_beam.soak:main',
            'live = smart_beam.live:main',
        ],
    },
)
