"""gaitspec: formally specified gait-phase state machines with C and Python code generation."""

__version__ = "0.1.0"
# Version of the generated-code format. The C runtime refuses to build against another one,
# and the Python runner refuses models generated for another one.
GENERATOR_FORMAT = 1
