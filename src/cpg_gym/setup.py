"""Install cpg_gym as an ament_python package (Gymnasium environment CpgFlight-v0)."""
from setuptools import find_packages, setup

package_name = 'cpg_gym'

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
    description='Gymnasium environment CpgFlight-v0: a learned policy corrects the CPG '
                'parameters of the in-process closed loop.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'gym_bench = cpg_gym.bench:main',
            'gym_evaluate = cpg_gym.evaluate:main',
        ],
    },
)
