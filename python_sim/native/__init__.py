"""Native targets: the compiled C step through cffi, and the Cortex-M4F build under QEMU."""
