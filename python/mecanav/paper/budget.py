"""The paper's hardware: what one single-loop iteration costs on the ATmega2560 master, and so
the fastest rate the paper's single loop could run at (:func:`single_loop_budget`)."""

from __future__ import annotations

#: Soft-float / integer cycle costs on the AVR (DESIGN section 6, measured with simavr).
AVR_CYCLES = {"fmul": 145, "fadd": 134, "fdiv": 487, "sqrt": 487, "sin": 1860, "cos": 1844,
              "atan2": 2960, "i2f": 134, "f2i": 134}
AVR_HZ = 16_000_000

#: Work of one single-loop iteration on the master (position + four wheel-speed PIDs), counted
#: operation by operation from the algorithms (docs/paper.md): (step, {op: count}).
SINGLE_LOOP_OPS = [
    ("encoder counts -> 4 wheel speeds (int->float, scale)", {"i2f": 4, "fmul": 4}),
    ("gyro word -> rate (int->float, scale)", {"i2f": 1, "fmul": 1}),
    ("least-squares forward kinematics (3x4 matrix times vector)", {"fmul": 12, "fadd": 9}),
    ("heading: one sin and one cos, rotate the twist to the field", {"sin": 1, "cos": 1, "fmul": 4, "fadd": 2}),
    ("pose integration (exact arc, 2nd-order terms)", {"fmul": 8, "fadd": 6, "fdiv": 1}),
    ("trapezoidal profile: distance to go, speed limit sqrt(2 a d)", {"fmul": 5, "fadd": 4, "sqrt": 2, "fdiv": 2}),
    ("position/heading feedback and rotation into the robot frame", {"fmul": 10, "fadd": 8, "atan2": 1}),
    ("inverse kinematics to 4 wheel speeds + desaturation", {"fmul": 9, "fadd": 8, "fdiv": 1}),
    ("4 wheel-speed PIDs (P, clamped I, filtered D, feedforward, clamp, duty)",
     {"fmul": 4 * 6, "fadd": 4 * 9, "f2i": 4}),
]
#: Overhead factor on the counted floating-point work: loads/stores, calls, compares, the UART
#: and SPI interrupt handlers. 1.5 is a round allowance (call/return and 4-byte float moves cost
#: ~20-40 cycles around every ~140-cycle operation).
OVERHEAD = 1.5
#: Bytes on each master<->slave line per iteration: the wire protocol's frames (docs/protocol.md:
#: payload + 6 framing bytes + COBS code + delimiter), as the SIL sends them once per loop tick.
UART_FRAME_BYTES = {"master->slave SLAVE_SETPOINT (2 x f32 + flags)": 9 + 6 + 1 + 1,
                    "slave->master SLAVE_STATUS (2 counts, 2 speeds, 2 duties, faults, ack)": 26 + 6 + 1 + 1}
GYRO_SPI_S = 4 * 8 / 2_000_000  # one 32-bit ADXRS450 transfer at SPI fosc/8 = 2 MHz


def single_loop_budget(uart_baud: int = 115200, rpm_hz: int = 1000) -> dict:
    """How fast the paper's master could run the single loop (position + RPM control in one loop).

    One iteration must, in sequence: read both slaves' counts (one frame each way per line; the
    two lines work in parallel), read the gyro, compute odometry + position control + four PIDs,
    and send the duties. Returns the step cycle counts, the times and the highest loop rate that
    divides ``rpm_hz`` (the SIL needs integer rate ratios) and fits the period.
    """
    rows = []
    total_cycles = 0
    for step, ops in SINGLE_LOOP_OPS:
        cyc = sum(AVR_CYCLES[o] * n for o, n in ops.items())
        rows.append((step, ops, cyc))
        total_cycles += cyc
    compute_s = OVERHEAD * total_cycles / AVR_HZ
    byte_s = 11.0 / uart_baud
    uart_s = sum(UART_FRAME_BYTES.values()) * byte_s
    period_s = compute_s + uart_s + GYRO_SPI_S
    max_hz = 1.0 / period_s
    candidates = [h for h in range(1, rpm_hz + 1) if rpm_hz % h == 0 and h <= max_hz]
    return {"steps": rows, "counted_cycles": total_cycles, "overhead": OVERHEAD,
            "compute_s": compute_s, "uart_bytes": dict(UART_FRAME_BYTES), "uart_byte_s": byte_s,
            "uart_s": uart_s, "gyro_s": GYRO_SPI_S, "period_s": period_s, "max_hz": max_hz,
            "rate_hz": max(candidates)}

