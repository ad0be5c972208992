; rig_ramp_fill(RampBatch* b): the ramp loop of Executor::fill_ring in AVR assembly (executor.h, RampBatch).
; The C++ loop spent ~295 cycles a step on its three 64-bit fixed-point sums in memory; here v, d and f live in
; registers for the whole batch (~120 cycles a step), so ramp plans keep up with 50 kHz.  Same arithmetic,
; bit for bit (pipeline/wavemaker/step_segments.py expand(); the simavr tests compare every step):
;   repeat n_left times, or until t > horizon:
;     ring[h] = (t << 1) | dir; h = h + 1 (a byte: 256 entries); *head = h; written++
;     if this was the last of n_left and stop_last: done (the segment's last step has no next interval)
;     v += d; d += j; f += v; t += f >> 44; f &= 2^44 - 1
; Registers: v r2..r9, d r10..r17, f r18..r25, Z -> the block; r0, r26..r29 scratch; r1 stays 0.

#define B_V 0
#define B_D 8
#define B_J 16
#define B_F 24
#define B_T 32
#define B_HORIZON 36
#define B_RING 40
#define B_HEAD 42
#define B_H 44
#define B_DIR 45
#define B_NLEFT 46
#define B_STOPLAST 47
#define B_WRITTEN 48

  .section .text.rig_ramp_fill,"ax",@progbits
  .global rig_ramp_fill
  .type rig_ramp_fill, @function
rig_ramp_fill:
  push r2
  push r3
  push r4
  push r5
  push r6
  push r7
  push r8
  push r9
  push r10
  push r11
  push r12
  push r13
  push r14
  push r15
  push r16
  push r17
  push r28
  push r29
  movw r30, r24
  ldd r2, Z+B_V+0
  ldd r3, Z+B_V+1
  ldd r4, Z+B_V+2
  ldd r5, Z+B_V+3
  ldd r6, Z+B_V+4
  ldd r7, Z+B_V+5
  ldd r8, Z+B_V+6
  ldd r9, Z+B_V+7
  ldd r10, Z+B_D+0
  ldd r11, Z+B_D+1
  ldd r12, Z+B_D+2
  ldd r13, Z+B_D+3
  ldd r14, Z+B_D+4
  ldd r15, Z+B_D+5
  ldd r16, Z+B_D+6
  ldd r17, Z+B_D+7
  ldd r18, Z+B_F+0
  ldd r19, Z+B_F+1
  ldd r20, Z+B_F+2
  ldd r21, Z+B_F+3
  ldd r22, Z+B_F+4
  ldd r23, Z+B_F+5
  ldd r24, Z+B_F+6
  ldd r25, Z+B_F+7
  std Z+B_WRITTEN, r1

.Lloop:
  ldd r0, Z+B_NLEFT
  tst r0
  brne 1f
  rjmp .Ldone
1:
  ; horizon - t < 0 (signed 32-bit): stop before writing this step
  ldd r26, Z+B_HORIZON+0
  ldd r27, Z+B_HORIZON+1
  ldd r28, Z+B_HORIZON+2
  ldd r29, Z+B_HORIZON+3
  ldd r0, Z+B_T+0
  sub r26, r0
  ldd r0, Z+B_T+1
  sbc r27, r0
  ldd r0, Z+B_T+2
  sbc r28, r0
  ldd r0, Z+B_T+3
  sbc r29, r0
  brpl 2f
  rjmp .Ldone
2:
  ; entry = (t << 1) | dir  -> r26:r27 ; address = ring + 2 h -> Y
  ldd r26, Z+B_T+0
  ldd r27, Z+B_T+1
  lsl r26
  rol r27
  ldd r0, Z+B_DIR
  or r26, r0
  ldd r28, Z+B_RING+0
  ldd r29, Z+B_RING+1
  ldd r0, Z+B_H
  add r28, r0
  adc r29, r1
  add r28, r0
  adc r29, r1
  st Y, r26
  std Y+1, r27
  ; h = h + 1 (256 entries: the byte wraps) ; *head = h
  inc r0
  std Z+B_H, r0
  ldd r28, Z+B_HEAD+0
  ldd r29, Z+B_HEAD+1
  st Y, r0
  ldd r0, Z+B_WRITTEN
  inc r0
  std Z+B_WRITTEN, r0
  ; n_left--, and the segment's last step: no advance
  ldd r0, Z+B_NLEFT
  dec r0
  std Z+B_NLEFT, r0
  brne 3f
  ldd r0, Z+B_STOPLAST
  tst r0
  breq 3f
  rjmp .Ldone
3:
  ; v += d
  add r2, r10
  adc r3, r11
  adc r4, r12
  adc r5, r13
  adc r6, r14
  adc r7, r15
  adc r8, r16
  adc r9, r17
  ; d += j
  ldd r0, Z+B_J+0
  add r10, r0
  ldd r0, Z+B_J+1
  adc r11, r0
  ldd r0, Z+B_J+2
  adc r12, r0
  ldd r0, Z+B_J+3
  adc r13, r0
  ldd r0, Z+B_J+4
  adc r14, r0
  ldd r0, Z+B_J+5
  adc r15, r0
  ldd r0, Z+B_J+6
  adc r16, r0
  ldd r0, Z+B_J+7
  adc r17, r0
  ; f += v
  add r18, r2
  adc r19, r3
  adc r20, r4
  adc r21, r5
  adc r22, r6
  adc r23, r7
  adc r24, r8
  adc r25, r9
  ; whole = (r25:r24:r23) >> 4 -> r28:r27:r26; f &= 2^44 - 1 (bits 44.. are r23's high nibble up)
  mov r26, r23
  swap r26
  andi r26, 0x0F
  mov r27, r24
  swap r27
  mov r28, r27
  andi r28, 0xF0
  or r26, r28
  andi r27, 0x0F
  mov r28, r25
  swap r28
  andi r28, 0xF0
  or r27, r28
  mov r28, r25
  swap r28
  andi r28, 0x0F
  andi r23, 0x0F
  clr r24
  clr r25
  ; t += whole (r28:r27:r26, 32-bit)
  ldd r0, Z+B_T+0
  add r0, r26
  std Z+B_T+0, r0
  ldd r0, Z+B_T+1
  adc r0, r27
  std Z+B_T+1, r0
  ldd r0, Z+B_T+2
  adc r0, r28
  std Z+B_T+2, r0
  ldd r0, Z+B_T+3
  adc r0, r1
  std Z+B_T+3, r0
  ldd r0, Z+B_NLEFT
  tst r0
  breq .Ldone
  rjmp .Lloop

.Ldone:
  std Z+B_V+0, r2
  std Z+B_V+1, r3
  std Z+B_V+2, r4
  std Z+B_V+3, r5
  std Z+B_V+4, r6
  std Z+B_V+5, r7
  std Z+B_V+6, r8
  std Z+B_V+7, r9
  std Z+B_D+0, r10
  std Z+B_D+1, r11
  std Z+B_D+2, r12
  std Z+B_D+3, r13
  std Z+B_D+4, r14
  std Z+B_D+5, r15
  std Z+B_D+6, r16
  std Z+B_D+7, r17
  std Z+B_F+0, r18
  std Z+B_F+1, r19
  std Z+B_F+2, r20
  std Z+B_F+3, r21
  std Z+B_F+4, r22
  std Z+B_F+5, r23
  std Z+B_F+6, r24
  std Z+B_F+7, r25
  pop r29
  pop r28
  pop r17
  pop r16
  pop r15
  pop r14
  pop r13
  pop r12
  pop r11
  pop r10
  pop r9
  pop r8
  pop r7
  pop r6
  pop r5
  pop r4
  pop r3
  pop r2
  ret
  .size rig_ramp_fill, .-rig_ramp_fill
