from glob import glob

from setuptools import find_packages, setup

package_name = "ductbot_control"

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
    maintainer="ductbot developers",
    maintainer_email="dev@ductbot.example.com",
    description="Reference trajectories and tracking controllers of ductbot",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "reference_publisher = ductbot_control.reference_publisher_node:main",
            "tracking_controller = ductbot_control.tracking_controller_node:main",
            "duct_localizer = ductbot_control.duct_localizer_node:main",
        ],
    },
)
