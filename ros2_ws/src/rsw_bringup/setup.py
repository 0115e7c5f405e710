from setuptools import find_packages, setup

package_name = "rsw_bringup"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        ("share/" + package_name + "/config", ["config/fastdds.xml"]),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="rsw developers",
    maintainer_email="dev@rsw.invalid",
    description="The runtime of rsw: launcher, process host and MCAP recorder.",
    license="Apache-2.0",
    # what `ros2 run rsw_bringup recorder` starts: install/rsw_bringup/lib/rsw_bringup/recorder
    entry_points={"console_scripts": ["recorder = rsw_bringup.recorder:main"]},
)
