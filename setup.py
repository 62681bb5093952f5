"""Install rules of the ament_python package shaped_cmd_ros."""
import os
from glob import glob

from setuptools import find_packages, setup
from setuptools.command.install_scripts import install_scripts

PACKAGE = 'shaped_cmd_ros'


class InstallScripts(install_scripts):
    """Executables that find their package without ``source install/setup.bash``.

    A console script looks its distribution up on ``sys.path`` (importlib.metadata): run
    by its path without the install's site-packages on PYTHONPATH, it died with a
    PackageNotFoundError traceback. Each script now puts that site-packages, found from
    its own location, first on ``sys.path``.
    """

    def write_script(self, script_name, contents, mode='t', *ignored):
        """Write the script with the line that finds the install's site-packages."""
        lib = os.path.relpath(self.get_finalized_command('install').install_lib,
                              self.install_dir)
        shebang, _, rest = contents.partition('\n')
        line = ('import os, sys; sys.path.insert(0, os.path.join(os.path.dirname('
                f'os.path.realpath(__file__)), {lib!r}))  # this install, without setup.bash')
        super().write_script(script_name, f'{shebang}\n{line}\n{rest}', mode, *ignored)


setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(include=[PACKAGE, PACKAGE + '.*']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + PACKAGE]),
        ('share/' + PACKAGE, ['package.xml']),
        ('share/' + PACKAGE + '/config', glob('config/*.yaml')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='shaped_cmd_ros maintainers',
    maintainer_email='maintainers@users.noreply.github.com',
    description='Smooth multi-mode shaped commands for flexible machines, for ROS 2.',
    license='Apache-2.0',
    cmdclass={'install_scripts': InstallScripts},
    entry_points={
        'console_scripts': [
            'shaper_node = shaped_cmd_ros.entry:shaper_node',
            'shaper_xy_node = shaped_cmd_ros.entry:shaper_xy_node',
            'plant_node = shaped_cmd_ros.entry:plant_node',
            'design = shaped_cmd_ros.entry:design',
            'demo = shaped_cmd_ros.entry:demo',
            'identify = shaped_cmd_ros.entry:identify',
        ],
    },
)
