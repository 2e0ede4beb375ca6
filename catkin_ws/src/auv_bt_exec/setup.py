"""catkin's view of the package: lets catkin_python_setup() make the devel space's auv_bt_exec
package (generated messages) and src/auv_bt_exec (the executive's modules) one package.
pip reads pyproject.toml; the same package list is given here."""
from setuptools import setup

try:
    from catkin_pkg.python_setup import generate_distutils_setup
except ImportError:          # outside a ROS environment: pyproject.toml says everything
    setup()
else:
    setup(**generate_distutils_setup(packages=["auv_bt_exec"], package_dir={"": "src"}))
