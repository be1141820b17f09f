"""Install script of the ascurve_ros package (ament_python layout)."""

from glob import glob

from setuptools import find_packages, setup

PACKAGE = 'ascurve_ros'

setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'test.*']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + PACKAGE]),
        ('share/' + PACKAGE, ['package.xml']),
        ('share/' + PACKAGE + '/config', glob('config/*.yaml')),
        ('share/' + PACKAGE + '/launch', glob('launch/*.launch.xml')),
    ],
    install_requires=['setuptools', 'numpy', 'scipy', 'numba', 'matplotlib', 'pyyaml', 'rosbags'],
    extras_require={
        'test': ['pytest', 'hypothesis'],
    },
    zip_safe=False,
    maintainer='ascurve_ros maintainers',
    maintainer_email='maintainers@ascurve-ros.invalid',
    description='Asymmetric S-curve motion profiles tuned to cancel a lightly damped mode.',
    license='Apache-2.0',
    python_requires='>=3.10',
    entry_points={
        'console_scripts': [
            'ascurve = ascurve_ros.cli.entry:main',
            'profile_server = ascurve_ros.nodes.entry:profile_server',
            'servo_sim = ascurve_ros.nodes.entry:servo_sim',
            'vibration_monitor = ascurve_ros.nodes.entry:vibration_monitor',
            'bag_recorder = ascurve_ros.nodes.entry:bag_recorder',
        ],
    },
)
