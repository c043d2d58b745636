"""ament_python package of the smart_beam benchmarks and soak (imports the nodes, never back)."""
import sys

from setuptools import find_packages, setup
from setuptools.command.develop import develop
from setuptools.command.install_scripts import install_scripts

PACKAGE = 'smart_beam_bench'

# What the benchmarks import, one entry per exec_depend of package.xml
# (test/test_packaging.py checks both lists).
INSTALL_REQUIRES = [
    'smart_beam_core',
    'smart_beam',
    'ros-jazzy-rclpy[fastrtps]',    # rclpy
    'ros-jazzy-common-interfaces',  # std_msgs, diagnostic_msgs
    'numpy',
    'psutil',
    'websockets',                   # live_client: a Foxglove client
]

# `ros2 run smart_beam_bench <name>` runs <prefix>/lib/smart_beam_bench/<name>; written by
# colcon and editable installs only, so that a pip install puts nothing on PATH (as in
# src/smart_beam/setup.py). Elsewhere: python -m smart_beam_bench.<name>.
ROS_EXECUTABLES = {
    'bench_ros': 'smart_beam_bench.bench_ros:main',
    'soak': 'smart_beam_bench.soak:main',
    'bench_dead_reader': 'smart_beam_bench.bench_dead_reader:main',
}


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
        if not self.no_ep:  # bdist_wheel sets no_ep: a wheel gets no executables
            for name, target in ROS_EXECUTABLES.items():
                self.write_script(name, ros_executable(target))


class DevelopRosExecutables(develop):
    """``setup.py develop`` (colcon --symlink-install, make setup): the same."""

    def install_wrapper_scripts(self, dist):
        super().install_wrapper_scripts(dist)
        if not self.exclude_scripts:
            for name, target in ROS_EXECUTABLES.items():
                self.write_script(name, ros_executable(target))


setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + PACKAGE]),
        ('share/' + PACKAGE, ['package.xml']),
    ],
    install_requires=INSTALL_REQUIRES,
    zip_safe=True,
    maintainer='smart_beam maintainers',
    maintainer_email='maintainers@users.noreply.smartbeam.example',
    description='Benchmarks and soak of the smart_beam ROS 2 node suite',
    license='Apache-2.0',
    tests_require=['pytest'],
    cmdclass={'install_scripts': InstallRosExecutables, 'develop': DevelopRosExecutables},
)
