from setuptools import find_packages, setup

package_name = "rsw_controller"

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
    description="Controller node: u = K_sigma_bar xbar with holds under DoS.",
    license="Apache-2.0",
    # what `ros2 run rsw_controller controller` starts: install/rsw_controller/lib/rsw_controller/controller
    entry_points={"console_scripts": ["controller = rsw_controller.controller_node:main"]},
)
