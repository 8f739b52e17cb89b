/* An empty stand-in for the step, in its own translation unit so that the compiler keeps the
 * call: a runner built with -DFW_NULL_STEP measures the loop around the step (loading the
 * inputs, recording and hashing the outputs), which a cost measurement subtracts. */
void fw_null_step(void *s, const void *p, const void *in, void *out);

void fw_null_step(void *s, const void *p, const void *in, void *out)
{
    (void)s;
    (void)p;
    (void)in;
    (void)out;
}
