"""ament_python package of the smart beam ROS 2 nodes (also installable with plain pip)."""
import os
import sys

from setuptools import find_packages, setup
from setuptools.command.develop import develop
from setuptools.command.install_scripts import install_scripts

PACKAGE = 'smart_beam'
# realpath: colcon's symlink install runs this file through a symlink in build/.
HERE = os.path.dirname(os.path.realpath(__file__))
# The ROS parameter file lives in the workspace's config/ beside the core's beam and
# controller files; it is installed into share/ so that an installed package finds it.
# setuptools wants a relative source path; relative to the working directory, because
# colcon runs this file from the build directory (where symlink installs resolve it).
PARAMS = os.path.relpath(os.path.join(HERE, '..', '..', 'config', 'smart_beam.yaml'))
LAUNCH = os.path.relpath(os.path.join(HERE, 'launch', 'smart_beam.launch.yaml'))

# What the nodes import, one entry per exec_depend of package.xml (test/test_packaging.py
# checks both lists): the ROS 2 Jazzy wheels on PyPI and the Python libraries.
INSTALL_REQUIRES = [
    'smart_beam_core',
    'ros-jazzy-rclpy[fastrtps]',    # rclpy, rcl_interfaces, rosgraph_msgs, the Fast DDS rmw
    'ros-jazzy-common-interfaces',  # std_msgs, geometry_msgs, diagnostic_msgs, std_srvs
    'numpy',
    'PyYAML',
    'matplotlib',
    'mcap',
    'foxglove-sdk',  # the live view (smart_beam.live)
]

# `ros2 run smart_beam <name>` runs <prefix>/lib/smart_beam/<name>. These are not console
# scripts, which a wheel (plain pip) would put on PATH, where `logger` shadows the system's
# command; colcon and editable installs write them into lib/smart_beam (setup.cfg) with the
# commands below. A pip install has the prefixed console scripts instead.
ROS_EXECUTABLES = {
    'plant': 'smart_beam.plant_node:main',
    'controller': 'smart_beam.controller_node:main',
    'logger': 'smart_beam.logger_node:main',
    'bringup': 'smart_beam.bringup:console_main',
    'live': 'smart_beam.live:main',
}
CONSOLE_SCRIPTS = [
    'smart-beam-plant = smart_beam.plant_node:main',
    'smart-beam-controller = smart_beam.controller_node:main',
    'smart-beam-logger = smart_beam.logger_node:main',
]


def ros_executable(target: str) -> str:
    """Return the text of an executable that calls ``module:function`` with this Python."""
    module, function = target.split(':')
    return (f'#!{sys.executable}\n'
            f'"""`ros2 run {PACKAGE}` executable: {target}."""\n'
            'import sys\n\n'
            f'from {module} import {function}\n\n'
            f'sys.exit({function}())\n')


class InstallRosExecutables(install_scripts):
    """``setup.py install`` (colcon): also write :data:`ROS_EXECUTABLES`."""

    def run(self):
        super().run()
        if not self.no_ep:  # bdist_wheel sets no_ep: a wheel gets console scripts only
            for name, target in ROS_EXECUTABLES.items():
                self.write_script(name, ros_executable(target))


class DevelopRosExecutables(develop):
    """``setup.py develop`` (colcon --symlink-install, make setup): the same."""

    def install_wrapper_scripts(self, dist):
        super().install_wrapper_scripts(dist)
        if not self.exclude_scripts:
            for name, target in ROS_EXECUTABLES.items():
                self.write_script(name, ros_executable(target))


data_files = [
    ('share/ament_index/resource_index/packages', ['resource/' + PACKAGE]),
    ('share/' + PACKAGE, ['package.xml']),
]
LAYOUT = os.path.relpath(os.path.join(HERE, '..', '..', 'config', 'foxglove_layout.json'))
if os.path.exists(PARAMS):
    data_files.append(('share/' + PACKAGE + '/config',
                       [PARAMS] + ([LAYOUT] if os.path.exists(LAYOUT) else [])))
if os.path.exists(LAUNCH):
    data_files.append(('share/' + PACKAGE + '/launch', [LAUNCH]))

setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    # the runs' transport profiles (--network loopback, --network lan)
    package_data={PACKAGE: ['fastdds_loopback_udp.xml', 'fastdds_lan_udp.xml']},
    data_files=data_files,
    install_requires=INSTALL_REQUIRES,
    zip_safe=True,
    maintainer='smart_beam maintainers',
    maintainer_email='maintainers@users.noreply.smartbeam.example',
    description='ROS 2 plant, sliding mode controller and logger nodes for the smart beam',
    license='Apache-2.0',
    tests_require=['pytest'],
    cmdclass={'install_scripts': InstallRosExecutables, 'develop': DevelopRosExecutables},
    entry_points={
        'console_scripts': CONSOLE_SCRIPTS,
        # `smart-beam run` and `smart-beam schema`: the core's CLI finds them here, without
        # importing them.
        'smart_beam_core.commands': ['run = smart_beam.bringup:main',
                                     'schema = smart_beam.schema:main'],
    },
)
