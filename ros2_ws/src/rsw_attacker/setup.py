from setuptools import find_packages, setup

package_name = "rsw_attacker"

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
    description="Attacker node: Bernoulli deception and DoS on the sensor-to-controller channel.",
    license="Apache-2.0",
    # what `ros2 run rsw_attacker attacker` starts: install/rsw_attacker/lib/rsw_attacker/attacker
    entry_points={"console_scripts": ["attacker = rsw_attacker.attacker_node:main"]},
)
