from setuptools import find_packages, setup

package_name = "rsw_analysis"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    package_data={package_name: ["py.typed"]},
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="rsw developers",
    maintainer_email="dev@rsw.invalid",
    description="Reading recorded rsw runs: inspection, recovery of truncated files, Monte Carlo studies.",
    license="Apache-2.0",
)
