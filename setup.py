"""Package layout: the folders agents/, metrics/, scenes/ and leaderboard/ install as navsim_lite.agents,
navsim_lite.metrics, navsim_lite.scenes and navsim_lite.leaderboard, so that nothing collides with other
distributions that ship top-level packages called ``agents`` or ``metrics``."""

from setuptools import find_packages, setup

MAPPED_FOLDERS = {
    "agents": "navsim_lite.agents",
    "metrics": "navsim_lite.metrics",
    "scenes": "navsim_lite.scenes",
    "leaderboard": "navsim_lite.leaderboard",
}

packages = find_packages(include=["navsim_lite", "navsim_lite.*"])
package_dir = {"navsim_lite": "navsim_lite"}
for folder, package in MAPPED_FOLDERS.items():
    package_dir[package] = folder
    packages.append(package)
    packages.extend(f"{package}.{sub}" for sub in find_packages(folder))

DATA_FILES = [
    "*.proto",
    "*.json",
    "*.pt",
    "*.onnx",
    "*.safetensors",
    "*.npz",
    "*.html",
    "*.css",
    "*.xml",
    "*.mcap",
]
setup(packages=packages, package_dir=package_dir, package_data={pkg: DATA_FILES for pkg in packages})
