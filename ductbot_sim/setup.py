from glob import glob

from setuptools import find_packages, setup

package_name = "ductbot_sim"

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
    description="Plant simulator of the ductbot skid-steered platform",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "platform_sim = ductbot_sim.platform_sim_node:main",
            "template_driver = ductbot_sim.template_driver_node:main",
        ],
    },
)
