from glob import glob

from setuptools import find_packages, setup

package_name = "dynamixel_driver"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    # the servo models' control tables (control_table.py loads them with importlib.resources)
    package_data={package_name: ["py.typed", "models/*.yaml", "models/tables/*.yaml"]},
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml", "README.md"]),
        ("share/" + package_name + "/config", glob("config/*.yaml") + glob("config/*.rules")),
        ("share/" + package_name + "/launch", glob("launch/*.xml")),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="Articulated robots stack maintainers",
    maintainer_email="maintainers@example.com",
    description="Dynamixel servo driver (Protocol 1.0 and 2.0, models as data) and bus emulator.",
    license="Apache-2.0",
    tests_require=["pytest"],
    entry_points={
        "console_scripts": [
            "dynamixel_driver_node = dynamixel_driver.node:main",
            "dynamixel_bus_emulator = dynamixel_driver.emulator:main",
        ]
    },
)
