"""gaitspec: formally specified gait-phase state machines with C and Python code generation."""

__version__ = "0.1.0"
# Version of the generated-code format. The C runtime refuses to build against another one,
# and the Python runner refuses models generated for another one. 2: bool inputs are uint8_t
# (nonzero is true), struct fields ordered by alignment, slots named for what they hold.
# 3: <NAME>_LIVE_PARAM(id) and <NAME>_ELOCKED, which the runtime's parameter policy needs.
GENERATOR_FORMAT = 3
