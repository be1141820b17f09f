"""
The package as a ROS 2 workspace sees it: ``colcon build`` layout and the launch file's names.

``colcon build`` (colcon from PyPI) into a temporary directory, with the repository as the only
base path, must give ``install/ascurve_ros/lib/ascurve_ros/<exe>`` for every console script
(what ``ros2 run ascurve_ros <exe>`` runs), the ament index marker, ``package.xml`` and the
config and launch files under ``share/ascurve_ros``.  The installed node must import from the
install space, and the installed ``ascurve demo`` must find its parameter files in the
install's share directory.  Every executable and parameter file the launch file names must
exist.
"""

import os
from pathlib import Path
import re
import subprocess
import sys
import xml.etree.ElementTree as ET

import pytest

ROOT = Path(__file__).resolve().parents[1]
PKG = 'ascurve_ros'


def console_scripts():
    text = (ROOT / 'setup.py').read_text()
    return sorted(re.findall(r"'(\w+) = ascurve_ros[\w.]*:(?:main|\1)'", text))


def test_console_scripts_are_the_contract():
    assert set(console_scripts()) == {'ascurve', 'profile_server', 'servo_sim',
                                      'vibration_monitor', 'bag_recorder'}


@pytest.fixture(scope='module')
def install(tmp_path_factory):
    ws = tmp_path_factory.mktemp('colcon')
    colcon = Path(sys.executable).parent / 'colcon'
    cmd = [str(colcon), '--log-base', str(ws / 'log'), 'build', '--base-paths', str(ROOT),
           '--build-base', str(ws / 'build'), '--install-base', str(ws / 'install')]
    done = subprocess.run(cmd, cwd=ws, capture_output=True, text=True, timeout=240)
    assert done.returncode == 0, done.stdout + done.stderr
    return ws / 'install'


def test_colcon_install_layout(install):
    prefix = install / PKG
    for exe in console_scripts():
        path = prefix / 'lib' / PKG / exe
        assert path.is_file(), path
        assert path.stat().st_mode & 0o111, '%s is not executable' % path
    assert (prefix / 'share' / 'ament_index' / 'resource_index' / 'packages' / PKG).is_file()
    share = prefix / 'share' / PKG
    assert (share / 'package.xml').is_file()
    for cfg in (ROOT / 'config').glob('*.yaml'):
        assert (share / 'config' / cfg.name).is_file(), cfg.name
    for launch in (ROOT / 'launch').glob('*.launch.xml'):
        assert (share / 'launch' / launch.name).is_file(), launch.name


def test_installed_node_runs_from_the_install_space(install, tmp_path):
    site = sorted((install / PKG / 'lib').glob('python3*/site-packages'))
    assert site, 'no site-packages in the install space'
    bad = tmp_path / 'bad.yaml'
    bad.write_text('/**/servo_sim:\n  ros__parameters:\n    tracking: magic\n')
    exe = install / PKG / 'lib' / PKG / 'servo_sim'
    code = ('import ascurve_ros, runpy, sys; print("FROM", ascurve_ros.__file__, flush=True); '
            'sys.argv = [%r, "--ros-args", "--params-file", %r]; '
            'runpy.run_path(%r, run_name="__main__")' % (str(exe), str(bad), str(exe)))
    env = {'PYTHONPATH': str(site[0]), 'PATH': '/usr/bin:/bin', 'HOME': str(tmp_path)}
    env.update({k: v for k, v in os.environ.items() if k.startswith(('LD_', 'ROS_', 'AMENT'))})
    done = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                          timeout=60, env=env, cwd=tmp_path)
    out = done.stdout + done.stderr
    assert done.returncode == 2, out
    assert 'FROM %s' % site[0] in out, out
    assert 'error: servo_sim cannot start: tracking must be one of ideal, servo' in out, out


def test_installed_demo_finds_its_parameter_files(install, tmp_path):
    # As after `source install/setup.bash`: the install's copy of the package first on the
    # path and the install on AMENT_PREFIX_PATH (the source tree is not where it looks).
    site = sorted((install / PKG / 'lib').glob('python3*/site-packages'))
    code = ('import ascurve_ros; from ascurve_ros.cli.demo import find_config; '
            'print(ascurve_ros.__file__); print(find_config("xy_stage.yaml")); '
            'print(find_config("paper_setup.yaml"))')
    env = dict(os.environ, PYTHONPATH=str(site[0]), AMENT_PREFIX_PATH=os.pathsep.join(
        [str(install / PKG)] + [p for p in os.environ.get('AMENT_PREFIX_PATH', '').split(
            os.pathsep) if p]))
    done = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                          timeout=60, env=env, cwd=tmp_path)
    assert done.returncode == 0, done.stdout + done.stderr
    module, xy, paper = done.stdout.split()
    share = install / PKG / 'share' / PKG / 'config'
    assert module.startswith(str(site[0]))
    assert (xy, paper) == (str(share / 'xy_stage.yaml'), str(share / 'paper_setup.yaml'))


def test_launch_file_names_existing_executables_and_files():
    scripts = set(console_scripts())
    launches = sorted((ROOT / 'launch').glob('*.launch.xml'))
    assert launches
    for launch in launches:
        root = ET.parse(launch).getroot()
        nodes = root.findall('.//node')
        assert {n.get('exec') for n in nodes} == {'profile_server', 'servo_sim',
                                                  'vibration_monitor'}
        for n in nodes:
            assert n.get('pkg') == PKG and n.get('exec') in scripts
        files = [a.get('default') for a in root.findall('arg') if a.get('name') == 'params_file']
        assert files, 'no params_file argument'
        # The setup argument picks config/<setup>.yaml; its default and each setup it names
        # in its description must be a file.
        setups = {a.get('name'): a for a in root.findall('arg')}.get('setup')
        choices = []
        if setups is not None:
            choices = [setups.get('default')] + re.findall(r'(\w+)(?:,|$)',
                                                           setups.get('description'))
        for f in files:
            m = re.fullmatch(r'\$\(find-pkg-share ascurve_ros\)/(.+)', f)
            assert m, f
            for setup in choices or [None]:
                rel = m.group(1).replace('$(var setup)', setup) if setup else m.group(1)
                assert (ROOT / rel).is_file(), (f, setup)
        for p in root.findall('.//param'):
            assert p.get('from') == '$(var params_file)'


def test_package_xml_declares_what_the_launch_file_needs():
    # rosdep installs exec_depends: `ros2 launch` itself, the XML front end, <node>.
    deps = {e.text for e in ET.parse(ROOT / 'package.xml').getroot().findall('exec_depend')}
    assert {'ros2launch', 'launch_xml', 'launch_ros'} <= deps
