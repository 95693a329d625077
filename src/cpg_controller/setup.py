"""Install cpg_controller as an ament_python package (ros2 run finds lib/cpg_controller/<exe>)."""
from glob import glob

from setuptools import find_packages, setup

package_name = 'cpg_controller'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', glob('config/*.yaml')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='CPG flapping-flight maintainers',
    maintainer_email='maintainers@cpg-flight.dev',
    description='Outer-loop flight controller (Eq. 18-20, glide PID, yaw damping, flight modes) publishing CPG parameters.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'flight_controller_node = cpg_controller.node:main',
        ],
    },
)
