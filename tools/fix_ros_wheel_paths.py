"""Point the ROS 2 wheels' exported CMake targets at this machine's Python.

The ros-jazzy-* wheels on PyPI were built in a manylinux image; their
`*__rosidl_generator_pyExport.cmake` files name that image's Python include
directory (/opt/python/cp311-cp311/include/python3.11) and numpy include
directory. CMake refuses an imported target whose include path does not exist,
so building any interface package (cpg_interfaces) fails with
"includes non-existent path". This rewrites those two paths, in the venv
only, to the running interpreter's. Idempotent.
"""
import pathlib
import re
import sys
import sysconfig

import numpy


def main(prefix: str) -> int:
    python_include = sysconfig.get_paths()['include']
    numpy_include = numpy.get_include()
    replacements = [
        (re.compile(r'/opt/python/cp3\d+-cp3\d+/include/python3\.\d+'), python_include),
        (re.compile(r'/opt/python/cp3\d+-cp3\d+/lib/python3\.\d+/site-packages/numpy/_core/include'),
         numpy_include),
    ]
    changed = 0
    for path in pathlib.Path(prefix, 'share').glob('*/cmake/*.cmake'):
        text = path.read_text()
        if '/opt/python/' not in text:
            continue
        for pattern, value in replacements:
            text = pattern.sub(value, text)
        path.write_text(text)
        changed += 1
    print(f'fix_ros_wheel_paths: {changed} CMake export files now point at {python_include}')
    return 0


if __name__ == '__main__':
    sys.exit(main(sys.argv[1] if len(sys.argv) > 1 else sys.prefix))
