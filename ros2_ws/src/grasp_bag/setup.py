from glob import glob

from setuptools import find_packages, setup

package_name = "grasp_bag"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        ("share/" + package_name + "/config", glob("config/*.yaml")),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="grasp maintainers",
    maintainer_email="maintainers@grasp.invalid",
    description="Episodes to and from rosbag2-compatible MCAP bags.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "record = grasp_bag.transport.record:main",
            "bag = grasp_bag.cli:main",
        ],
    },
)
