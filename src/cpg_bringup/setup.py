"""Install cpg_bringup as an ament_python package (ros2 run finds lib/cpg_bringup/<exe>)."""
from glob import glob

from setuptools import find_packages, setup

package_name = 'cpg_bringup'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        # The workspace's config/ (parameter files, scenarios, the envelope table): the
        # installed share is where `loop_config.config_root` looks first.
        ('share/' + package_name + '/config',
         sorted(glob('../../config/*.yaml') + glob('../../config/*.npz')
                + glob('../../config/*.json') + glob('../../config/*.xml')
                + glob('../../config/*.md'))),
        ('share/' + package_name + '/config/scenarios', sorted(glob('../../config/scenarios/*.yaml'))),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='CPG flapping-flight maintainers',
    maintainer_email='maintainers@cpg-flight.dev',
    description='Composition of the stack: launcher, topic recorder, in-process closed loop, scenarios and analyses.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'recorder_node = cpg_bringup.recorder_node:main',
            'read_recording = cpg_bringup.recording.reader:main',
            'rclpy_pingpong = cpg_bringup.pingpong:main',
            'cpg_trim = cpg_bringup.orbits.trim:main',
            'cpg_param = cpg_bringup.param_cli:main',
            'live_view = cpg_bringup.live_view:main',
            'cpg_montecarlo = cpg_bringup.studies.montecarlo:main',
        ],
    },
)
