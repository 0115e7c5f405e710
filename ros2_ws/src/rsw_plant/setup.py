from setuptools import find_packages, setup

package_name = "rsw_plant"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="rsw developers",
    maintainer_email="dev@rsw.invalid",
    description="Plant node: switched linear system with plant-side switching.",
    license="Apache-2.0",
    # what `ros2 run rsw_plant plant` starts: install/rsw_plant/lib/rsw_plant/plant
    entry_points={"console_scripts": ["plant = rsw_plant.plant_node:main"]},
)
