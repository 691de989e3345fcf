from glob import glob

from setuptools import find_packages, setup

package_name = "ductbot_bringup"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        ("share/" + package_name + "/config/scenarios", glob("config/scenarios/*.yaml")),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="ductbot developers",
    maintainer_email="dev@ductbot.example.com",
    description="Bringup, recorder, scenarios and the ductbot CLI",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "bringup = ductbot_bringup.graph.bringup:main",
            "recorder = ductbot_bringup.bags.recorder:main",
            "ductbot = ductbot_bringup.cli.main:main",
        ],
    },
)
