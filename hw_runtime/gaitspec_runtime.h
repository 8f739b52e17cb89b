/* gaitspec C runtime: the side of the hardware loop that runs a generated step function.
 *
 * Generator and runtime are locked by format, after nanopb's PB_PROTO_HEADER_VERSION: every
 * generated header defines GAITSPEC_GENERATED_FORMAT (and <NAME>_GENERATOR_FORMAT). This header
 * refuses to build against generated code of another format, whichever of the two is included
 * first: when the generated header comes first the check is here, otherwise the generated header
 * checks GAITSPEC_RUNTIME_FORMAT itself. Two generated headers of different formats in one
 * translation unit redefine GAITSPEC_GENERATED_FORMAT differently, which compilers reject too.
 */
#ifndef GAITSPEC_RUNTIME_H
#define GAITSPEC_RUNTIME_H

/* The generated-code format this runtime is written for (gaitspec.GENERATOR_FORMAT). */
#define GAITSPEC_RUNTIME_FORMAT 3

#if defined(GAITSPEC_GENERATED_FORMAT) && (GAITSPEC_GENERATED_FORMAT != GAITSPEC_RUNTIME_FORMAT)
#error "generated code has another gaitspec format than this runtime: regenerate it with `gaitspec generate`"
#endif

#endif /* GAITSPEC_RUNTIME_H */
