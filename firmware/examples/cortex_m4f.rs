//! The firmware as a Cortex-M4F image: what a port's `main` looks like, and
//! the proof that the tick links for the target with no allocator and no
//! `std`. The clock and the delay are the core's own cycle counter (every
//! Cortex-M3 and up has one); the UART, the drives and the IMU are the
//! chip's and the robot's, so here they are stubs marking where a port's
//! HAL types go (their values behind `black_box`, so that the image keeps
//! the whole tick: decoding, every state, every message).
//!
//! `cargo build --release --target thumbv7em-none-eabihf -p quadfirmware
//! --example cortex_m4f --features cortex-m-example`

#![no_std]
#![no_main]

use core::hint::black_box;
use core::panic::PanicInfo;

use cortex_m::peripheral::DWT;
use cortex_m_rt::entry;
use embedded_hal::delay::DelayNs;
use quadfirmware::{BaseSensors, Clock, Config, Drives, Firmware, ImuSample, JointSample};
use quadproto::{JointCommand, NUM_JOINTS};

/// The core clock after the port's clock set-up (an STM32F405 at full
/// speed).
const CPU_HZ: u32 = 168_000_000;
const CYCLES_PER_US: u64 = (CPU_HZ / 1_000_000) as u64;

/// Microseconds from the cycle counter, extended to 64 bits: the 32-bit
/// counter wraps every 25 s at 168 MHz, and the 400 Hz loop reads the clock
/// far more often than that.
struct CycleClock {
    last: u32,
    cycles: u64,
}

impl Clock for CycleClock {
    fn now_us(&mut self) -> u64 {
        let now = DWT::cycle_count();
        self.cycles += now.wrapping_sub(self.last) as u64;
        self.last = now;
        self.cycles / CYCLES_PER_US
    }
}

/// Busy-waits on the cycle counter (a port with a low-power wait, or an
/// RTOS, uses its own).
struct CycleDelay;

impl DelayNs for CycleDelay {
    fn delay_ns(&mut self, ns: u32) {
        let cycles = (ns as u64 * CYCLES_PER_US / 1000) as u32;
        let start = DWT::cycle_count();
        while DWT::cycle_count().wrapping_sub(start) < cycles {}
    }
}

/// The HAL's serial port goes here (its `embedded_io` implementation, fed
/// by DMA or an interrupt).
struct Uart;

impl embedded_io::ErrorType for Uart {
    type Error = embedded_io::ErrorKind;
}

impl embedded_io::ReadReady for Uart {
    fn read_ready(&mut self) -> Result<bool, Self::Error> {
        Ok(black_box(false))
    }
}

impl embedded_io::Read for Uart {
    fn read(&mut self, buf: &mut [u8]) -> Result<usize, Self::Error> {
        black_box(&mut *buf);
        Ok(black_box(0usize).min(buf.len()))
    }
}

impl embedded_io::Write for Uart {
    fn write(&mut self, buf: &[u8]) -> Result<usize, Self::Error> {
        Ok(black_box(buf).len())
    }
    fn flush(&mut self) -> Result<(), Self::Error> {
        Ok(())
    }
}

/// The robot's drive bus (CAN, EtherCAT, RS-485) goes here.
struct DriveBus;

impl Drives for DriveBus {
    fn read(&mut self) -> JointSample {
        black_box(JointSample::default())
    }
    fn set_targets(&mut self, targets: &[JointCommand; NUM_JOINTS]) {
        black_box(targets);
    }
    fn off(&mut self) {}
    fn fault(&mut self) -> Option<u16> {
        black_box(None)
    }
}

/// The IMU (SPI or I2C) goes here.
struct Imu;

impl BaseSensors for Imu {
    fn imu(&mut self) -> ImuSample {
        black_box(ImuSample::default())
    }
}

// What docs/PROTOCOL.md 5.6 tells a port to budget for the firmware's state.
const _: () = assert!(core::mem::size_of::<Firmware<Uart, CycleClock, DriveBus, Imu>>() < 1024);

#[entry]
fn main() -> ! {
    let Some(mut cp) = cortex_m::Peripherals::take() else {
        // Taken once, here; a second take is a bug in the port.
        halt()
    };
    cp.DCB.enable_trace();
    cp.DWT.enable_cycle_counter();
    // The default robot's mass and longest leg segment (docs/PROTOCOL.md
    // 5.5); a boot id from the chip's random number generator or a boot
    // counter in flash.
    let Some(config) = Config::for_robot(49.4, 0.35, 0x5A17_0000) else {
        halt()
    };
    let clock = CycleClock {
        last: DWT::cycle_count(),
        cycles: 0,
    };
    let mut firmware = Firmware::new(Uart, clock, DriveBus, Imu, config);
    firmware.run(&mut CycleDelay)
}

/// A firmware that stops sends no State: the PC stops within 25 ms, and
/// the drives' own command timeout must take them to a safe state.
fn halt() -> ! {
    loop {
        cortex_m::asm::nop();
    }
}

#[panic_handler]
fn panic(_: &PanicInfo) -> ! {
    halt()
}
