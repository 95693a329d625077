"""Install cpg_flight_sim as an ament_python package (ros2 run finds lib/cpg_flight_sim/<exe>)."""
from glob import glob

from setuptools import find_packages, setup

package_name = 'cpg_flight_sim'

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
    description='Flapping-wing vehicle simulator: blade-element aerodynamics on a 6-DOF rigid body (Eq. 4-17, 21-22), as a hardware-in-the-loop stand-in node.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'flight_sim_node = cpg_flight_sim.node:main',
        ],
    },
)
