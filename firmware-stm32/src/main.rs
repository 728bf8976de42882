//! The STM32F405 flight firmware: the `flight` application on the board's peripherals
//! (pins, buses and rates in [`board`]), under RTIC 2.
//!
//! | priority | task | does |
//! |---|---|---|
//! | 3 | `USART1/2/3` receive interrupts | move each received byte into its ring (`sensor_drivers::uart`), count overruns |
//! | 2 | `EXTI0`, the ADIS16405 data-ready line | stamp the sample with TIM2 board time and hand it to the tick |
//! | 0 | `idle`: the tick | GPS and command bytes into the application, `FlightApp::tick` (IMU burst, propagation, NSP polls, fusion, telemetry), watchdog |
//!
//! RTIC rather than embassy: the drivers are blocking embedded-hal 1.0 / embedded-io
//! 0.6 code, which RTIC's hardware tasks run as they are, and the priorities above are
//! interrupt priorities with no executor between them; embassy-stm32 0.6 would need
//! async drivers on embedded-io 0.7. The tick runs in `idle` so the application and its
//! filter live on the stack, which `memory.x` puts in the core-coupled RAM (no DMA
//! there, and none is needed).
//!
//! The reset cause and the last panic's location (kept in the RTC backup registers,
//! `persist.rs`) go into every status packet.
//!
//! `src/pil.rs` is the same application on a board layer QEMU models, flown by
//! `host-sim pil` (processor in the loop).
//!
//! Built for the host this prints how to build it.
#![cfg_attr(target_os = "none", no_std, no_main)]
#![deny(unsafe_code)]

#[cfg(target_os = "none")]
mod board;

#[cfg(not(target_os = "none"))]
fn main() {
    eprintln!(
        "firmware-stm32 is the STM32F405 flight build: \
         cargo build --release -p firmware-stm32 --target thumbv7em-none-eabihf \
         (the fixed-input timing program: --example fixed_input)"
    );
}

#[cfg(target_os = "none")]
mod config;
#[cfg(target_os = "none")]
mod persist;
#[cfg(target_os = "none")]
mod rx;

#[cfg(target_os = "none")]
#[rtic::app(device = stm32f4xx_hal::pac, peripherals = true)]
mod app {
    use core::cell::RefCell;

    use defmt_rtt as _;
    use embedded_hal_bus::spi::ExclusiveDevice;
    use flight::app::{BoardInfo, FlightApp, Hardware};
    use flight::ports::AdisImu;
    use heapless::spsc::{Consumer, Queue};
    use sensor_drivers::adis16405::Timing;
    use sensor_drivers::ss411::{Ss411, Ss411Config};
    use sensor_drivers::star_tracker::{StarTracker, StarTrackerConfig};
    use sensor_drivers::uart::{RingUart, Rs485Tx, RxCounters, RxFeeder, SharedUart};
    use stm32f4xx_hal::gpio::{Edge, Input, Output, PA1, PB0, PB1, PB12, PinState};
    use stm32f4xx_hal::pac;
    use stm32f4xx_hal::prelude::*;
    use stm32f4xx_hal::rcc::Config;
    use stm32f4xx_hal::serial::{self, Rx, Serial, Tx};
    use stm32f4xx_hal::spi::{Mode, Phase, Polarity, Spi};
    use stm32f4xx_hal::timer::CounterUs;
    use stm32f4xx_hal::watchdog::IndependentWatchdog;

    use crate::board::{self, BoardTime, CycleClock, CycleDelay};

    type ImuSpi = ExclusiveDevice<Spi<pac::SPI2>, PB12<Output>, CycleDelay>;
    type NspUart = RingUart<'static, Rs485Tx<Tx<pac::USART2>, PA1<Output>>>;

    #[shared]
    struct Shared {
        /// TIM2 count of the last data-ready edge not yet taken by the tick.
        tick: Option<u32>,
        /// Data-ready edges that came before the tick had taken the previous one.
        missed: u32,
    }

    #[local]
    struct Local {
        drdy: PB0<Input>,
        timer: CounterUs<pac::TIM2>,
        nsp_rx: Rx<pac::USART2>,
        nsp_feed: RxFeeder<'static>,
        gps_rx: Rx<pac::USART3>,
        gps_feed: RxFeeder<'static>,
        tc_rx: Rx<pac::USART1>,
        tc_feed: RxFeeder<'static>,
        imu_spi: ImuSpi,
        imu_reset: PB1<Output>,
        nsp: NspUart,
        gps: Consumer<'static, u8>,
        tc: Consumer<'static, u8>,
        tm: Tx<pac::USART1>,
        watchdog: IndependentWatchdog,
        board_info: BoardInfo,
    }

    #[init(local = [
        nsp_q: Queue<u8, { board::NSP_RING }> = Queue::new(),
        gps_q: Queue<u8, { board::GPS_RING }> = Queue::new(),
        tc_q: Queue<u8, { board::TC_RING }> = Queue::new(),
        nsp_counts: RxCounters = RxCounters::new(),
        gps_counts: RxCounters = RxCounters::new(),
        tc_counts: RxCounters = RxCounters::new(),
    ])]
    fn init(ctx: init::Context) -> (Shared, Local) {
        let dp = ctx.device;
        let mut core = ctx.core;
        // Why the last reset happened (RCC_CSR), then clear the flags.
        let csr = dp.RCC.csr().read();
        let reset_cause = [
            csr.wdgrstf().bit_is_set(),
            csr.sftrstf().bit_is_set(),
            csr.porrstf().bit_is_set(),
            csr.padrstf().bit_is_set(),
            csr.borrstf().bit_is_set(),
            csr.lpwrrstf().bit_is_set(),
            csr.wwdgrstf().bit_is_set(),
        ]
        .iter()
        .enumerate()
        .fold(0u8, |m, (i, &b)| m | (u8::from(b) << i));
        dp.RCC.csr().modify(|_, w| w.rmvf().set_bit());
        // The backup registers: PWR clock on, backup-domain writes allowed.
        dp.RCC.apb1enr().modify(|_, w| w.pwren().set_bit());
        dp.PWR.cr().modify(|_, w| w.dbp().set_bit());
        let (boots, panic_line, panic_file) = crate::persist::boot(dp.RTC);
        let board_info = BoardInfo {
            reset_cause,
            boots,
            panic_line,
            panic_file,
        };
        defmt::info!("boot {}: {}", boots, board_info);
        let mut rcc = dp.RCC.freeze(
            Config::hse(board::HSE_HZ.Hz())
                .sysclk(board::SYSCLK_HZ.Hz())
                .pclk1(42.MHz())
                .pclk2(84.MHz()),
        );
        core.DCB.enable_trace();
        core.DWT.enable_cycle_counter();
        // Keep the debug port (RTT, probe-rs) alive while `idle` sleeps in `wfi`.
        dp.DBGMCU.cr().modify(|_, w| w.dbg_sleep().set_bit());
        let mut syscfg = dp.SYSCFG.constrain(&mut rcc);
        let mut exti = dp.EXTI;
        let gpioa = dp.GPIOA.split(&mut rcc);
        let gpiob = dp.GPIOB.split(&mut rcc);

        // ADIS16405: SPI2 mode 3, CS, reset held high, data ready on EXTI0.
        let spi = Spi::new(
            dp.SPI2,
            (Some(gpiob.pb13), Some(gpiob.pb14), Some(gpiob.pb15)),
            Mode {
                polarity: Polarity::IdleHigh,
                phase: Phase::CaptureOnSecondTransition,
            },
            board::IMU_SPI_HZ.Hz(),
            &mut rcc,
        );
        let cs = gpiob.pb12.into_push_pull_output_in_state(PinState::High);
        let imu_spi = match ExclusiveDevice::new(spi, cs, CycleDelay) {
            Ok(d) => d,
            Err(e) => match e {},
        };
        let imu_reset = gpiob.pb1.into_push_pull_output_in_state(PinState::High);
        let mut drdy = gpiob.pb0.into_pull_up_input();
        drdy.make_interrupt_source(&mut syscfg);
        drdy.trigger_on_edge(&mut exti, Edge::Falling);
        drdy.enable_interrupt(&mut exti);

        // Board time: TIM2 free-running at 1 MHz over its whole 32 bits.
        let mut timer = dp.TIM2.counter_us(&mut rcc);
        if timer.start(u32::MAX.micros()).is_err() {
            defmt::error!("TIM2 did not start");
        }

        // The three UARTs, receive interrupts on.
        let uart_config = |baud: u32| serial::config::Config::default().baudrate(baud.bps());
        let (nsp_tx, mut nsp_rx) = Serial::new(
            dp.USART2,
            (gpioa.pa2, gpioa.pa3),
            uart_config(board::NSP_BAUD),
            &mut rcc,
        )
        .unwrap_or_else(|_| panic!("USART2 configuration"))
        .split();
        let (_gps_tx, mut gps_rx) = Serial::new(
            dp.USART3,
            (gpiob.pb10, gpiob.pb11),
            uart_config(board::GPS_BAUD),
            &mut rcc,
        )
        .unwrap_or_else(|_| panic!("USART3 configuration"))
        .split();
        let (tm, mut tc_rx) = Serial::new(
            dp.USART1,
            (gpioa.pa9, gpioa.pa10),
            uart_config(board::TM_BAUD),
            &mut rcc,
        )
        .unwrap_or_else(|_| panic!("USART1 configuration"))
        .split();
        nsp_rx.listen();
        gps_rx.listen();
        tc_rx.listen();

        let de = gpioa.pa1.into_push_pull_output_in_state(PinState::Low);
        let nsp_counts: &'static RxCounters = ctx.local.nsp_counts;
        let gps_counts: &'static RxCounters = ctx.local.gps_counts;
        let tc_counts: &'static RxCounters = ctx.local.tc_counts;
        let (nsp_p, nsp_c) = ctx.local.nsp_q.split();
        let (gps_p, gps_c) = ctx.local.gps_q.split();
        let (tc_p, tc_c) = ctx.local.tc_q.split();
        let nsp = RingUart::new(nsp_c, Rs485Tx::new(nsp_tx, de), nsp_counts);

        let mut watchdog = IndependentWatchdog::new(dp.IWDG);
        watchdog.start(board::WATCHDOG_MS.millis());
        defmt::info!("board up: {} Hz tick", board::TICK_HZ);
        (
            Shared {
                tick: None,
                missed: 0,
            },
            Local {
                drdy,
                timer,
                nsp_rx,
                nsp_feed: RxFeeder::new(nsp_p, nsp_counts),
                gps_rx,
                gps_feed: RxFeeder::new(gps_p, gps_counts),
                tc_rx,
                tc_feed: RxFeeder::new(tc_p, tc_counts),
                imu_spi,
                imu_reset,
                nsp,
                gps: gps_c,
                tc: tc_c,
                tm,
                watchdog,
                board_info,
            },
        )
    }

    #[task(binds = USART2, priority = 3, local = [nsp_rx, nsp_feed])]
    fn nsp_rx(ctx: nsp_rx::Context) {
        crate::rx::take_bytes(ctx.local.nsp_rx, ctx.local.nsp_feed);
    }

    #[task(binds = USART3, priority = 3, local = [gps_rx, gps_feed])]
    fn gps_rx(ctx: gps_rx::Context) {
        crate::rx::take_bytes(ctx.local.gps_rx, ctx.local.gps_feed);
    }

    #[task(binds = USART1, priority = 3, local = [tc_rx, tc_feed])]
    fn tc_rx(ctx: tc_rx::Context) {
        crate::rx::take_bytes(ctx.local.tc_rx, ctx.local.tc_feed);
    }

    #[task(binds = EXTI0, priority = 2, local = [drdy, timer], shared = [tick, missed])]
    fn data_ready(mut ctx: data_ready::Context) {
        ctx.local.drdy.clear_interrupt_pending_bit();
        let count = ctx.local.timer.now().ticks();
        let late = ctx.shared.tick.lock(|t| t.replace(count).is_some());
        if late {
            ctx.shared.missed.lock(|m| *m = m.wrapping_add(1));
        }
    }

    #[idle(
        local = [imu_spi, imu_reset, nsp, gps, tc, tm, watchdog, board_info],
        shared = [tick, missed]
    )]
    fn idle(mut ctx: idle::Context) -> ! {
        let _ = ctx.local.imu_reset;
        let bus = RefCell::new(ctx.local.nsp);
        let mut hw = Hardware {
            imu: AdisImu::new(
                ctx.local.imu_spi,
                CycleDelay,
                Timing::default(),
                crate::config::adis_setup(),
            ),
            sun1: Ss411::with_clock(
                SharedUart::new(&bus),
                CycleDelay,
                CycleClock::default(),
                Ss411Config {
                    address: 0x39,
                    ..Ss411Config::default()
                },
            ),
            sun2: Ss411::with_clock(
                SharedUart::new(&bus),
                CycleDelay,
                CycleClock::default(),
                Ss411Config {
                    address: 0x3A,
                    ..Ss411Config::default()
                },
            ),
            star: StarTracker::with_clock(
                SharedUart::new(&bus),
                CycleDelay,
                CycleClock::default(),
                StarTrackerConfig::default(),
            ),
        };
        let mut app: FlightApp<32> = match FlightApp::new(crate::config::app_config()) {
            Ok(a) => a,
            Err(e) => panic!(
                "flight configuration refused: {:?}",
                defmt::Debug2Format(&e)
            ),
        };
        app.set_board_info(*ctx.local.board_info);
        let mut time = BoardTime::default();
        let mut chunk = [0u8; 64];
        let mut ticks: u32 = 0;
        loop {
            let Some(count) = ctx.shared.tick.lock(Option::take) else {
                // Sleep until the next interrupt. The flag is checked again with
                // interrupts masked: an edge between the check and `wfi` stays pending
                // and wakes the core at once (the handler runs when the mask lifts).
                cortex_m::interrupt::free(|_| {
                    if ctx.shared.tick.lock(|t| t.is_none()) {
                        cortex_m::asm::wfi();
                    }
                });
                continue;
            };
            let now = time.extend(count);
            loop {
                let n = crate::rx::dequeue_into(ctx.local.gps, &mut chunk);
                if n == 0 {
                    break;
                }
                app.gps_rx(now, &chunk[..n]);
            }
            loop {
                let n = crate::rx::dequeue_into(ctx.local.tc, &mut chunk);
                if n == 0 {
                    break;
                }
                app.uplink_rx(now, &chunk[..n], ctx.local.tm);
            }
            let start = cortex_m::peripheral::DWT::cycle_count();
            app.tick(now, &mut hw, ctx.local.tm);
            app.set_last_tick_cycles(cortex_m::peripheral::DWT::cycle_count().wrapping_sub(start));
            // Alive: data-ready interrupts arrive and the tick completes.
            ctx.local.watchdog.feed();
            ticks = ticks.wrapping_add(1);
            if ticks.is_multiple_of(u32::from(board::TICK_HZ)) {
                let missed = ctx.shared.missed.lock(|m| *m);
                defmt::info!(
                    "t {} µs: {}, missed data-ready {}, last tick {} cycles",
                    now,
                    app.status(),
                    missed,
                    cortex_m::peripheral::DWT::cycle_count().wrapping_sub(start)
                );
            }
        }
    }
}
