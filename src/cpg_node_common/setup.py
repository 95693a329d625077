"""Install cpg_node_common as an ament_python package (a library, no executables)."""
from setuptools import find_packages, setup

package_name = 'cpg_node_common'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='CPG flapping-flight maintainers',
    maintainer_email='maintainers@cpg-flight.dev',
    description='What the three node packages share on the ROS side.',
    license='Apache-2.0',
)
