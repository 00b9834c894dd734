//! The full-screen loop: raw mode and the alternate screen, restored on every way out
//! (`q`, Ctrl-C, SIGINT / SIGTERM / SIGHUP, an error, a panic); keys to actions through the
//! node's parameter services.

use std::io::{self, Stdout};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use crossterm::event::{self, Event as TermEvent, KeyCode, KeyEventKind, KeyModifiers};
use crossterm::execute;
use crossterm::terminal::{
    disable_raw_mode, enable_raw_mode, EnterAlternateScreen, LeaveAlternateScreen,
};
use ratatui::backend::CrosstermBackend;
use ratatui::Terminal;
use ros2_client::ParameterValue;

use super::link::Link;
use super::model::{action_for, next_method, Action, Model, Notice};
use super::target::MonitorError;

/// One frame every this long: 15 Hz.
pub const FRAME: Duration = Duration::from_millis(66);

/// Puts the terminal back as it was. Idempotent; called on drop and from the panic hook.
fn restore() {
    let _ = disable_raw_mode();
    let _ = execute!(io::stdout(), LeaveAlternateScreen, crossterm::cursor::Show);
}

/// Ends the process when its terminal hangs up (the window closed, the tmux session killed).
/// Nothing else would: the SIGHUP can go to a shell in between, and crossterm 0.29's
/// `event::poll` then spins at full CPU without ever returning (its tty reads EOF, which it
/// takes for no event), so the loop below never sees a flag. A thread polls stdin for
/// POLLHUP every 200 ms and exits (code 2); there is no terminal left to restore.
fn watch_for_hangup() {
    let spawned = std::thread::Builder::new()
        .name("hangup".into())
        .spawn(|| loop {
            let mut fd = libc::pollfd {
                fd: libc::STDIN_FILENO,
                events: 0,
                revents: 0,
            };
            // SAFETY: one valid pollfd, for the duration of the call.
            let n = unsafe { libc::poll(&mut fd, 1, 200) };
            if n > 0 && fd.revents & (libc::POLLHUP | libc::POLLNVAL | libc::POLLERR) != 0 {
                // (Not eprintln!, which panics when stderr is that terminal.)
                let _ = io::Write::write_all(
                    &mut io::stderr(),
                    b"error: monitor: the terminal hung up\n",
                );
                std::process::exit(2);
            }
            if n != 0 {
                // Interrupted (or an event not asked for): no busy loop either way.
                std::thread::sleep(Duration::from_millis(200));
            }
        });
    // Without the thread the monitor still runs; it just does not notice a hangup.
    drop(spawned);
}

/// Raw mode and the alternate screen for as long as it lives.
struct Screen {
    terminal: Terminal<CrosstermBackend<Stdout>>,
}

impl Screen {
    fn enter() -> Result<Screen, MonitorError> {
        let term = |e: io::Error| MonitorError::Terminal(e.to_string());
        enable_raw_mode().map_err(term)?;
        // From here on the terminal is restored whatever happens, a panic included.
        let previous = std::panic::take_hook();
        std::panic::set_hook(Box::new(move |info| {
            restore();
            previous(info);
        }));
        let entered = execute!(io::stdout(), EnterAlternateScreen, crossterm::cursor::Hide)
            .map_err(term)
            .and_then(|_| Terminal::new(CrosstermBackend::new(io::stdout())).map_err(term));
        match entered {
            Ok(terminal) => Ok(Screen { terminal }),
            Err(e) => {
                restore();
                Err(e)
            }
        }
    }
}

impl Drop for Screen {
    fn drop(&mut self) {
        restore();
    }
}

/// Sends the parameter change of `action` and says so on screen.
fn act(action: Action, model: &mut Model, link: &mut Link, now: Instant) {
    let Some((_, status)) = &model.status else {
        model.notice = Some(Notice {
            text: "no allocation_status from the node yet: nothing to change".into(),
            refused: true,
        });
        return;
    };
    let (name, value, text) = match action {
        Action::Quit => return,
        Action::CycleMethod => {
            let next = next_method(&status.method).as_str().to_string();
            (
                "method".to_string(),
                ParameterValue::String(next.clone()),
                next,
            )
        }
        Action::ToggleThruster(i) => {
            let (Some(thruster), Some(enabled)) = (status.name.get(i), status.enabled.get(i))
            else {
                return;
            };
            (
                format!("thrusters.{thruster}.enabled"),
                ParameterValue::Boolean(!enabled),
                (!enabled).to_string(),
            )
        }
    };
    model.notice = Some(Notice {
        text: format!("setting {name} = {text} ..."),
        refused: false,
    });
    link.set(&name, value, now);
}

/// Runs the live view until `q`, Ctrl-C or a signal.
pub fn run(mut link: Link, mut model: Model) -> Result<(), MonitorError> {
    let stop = Arc::new(AtomicBool::new(false));
    for sig in [
        signal_hook::consts::SIGINT,
        signal_hook::consts::SIGTERM,
        signal_hook::consts::SIGHUP,
    ] {
        signal_hook::flag::register(sig, Arc::clone(&stop))
            .map_err(|e| MonitorError::Terminal(format!("cannot install signal handlers: {e}")))?;
    }
    watch_for_hangup();
    let mut screen = Screen::enter()?;
    let term = |e: io::Error| MonitorError::Terminal(e.to_string());
    while !stop.load(Ordering::Relaxed) {
        let now = Instant::now();
        link.feed(&mut model, now);
        screen
            .terminal
            .draw(|f| super::view::draw(f, &model, now))
            .map_err(term)?;
        let deadline = now + FRAME;
        // Keys until the next frame is due.
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            if left.is_zero() || !event::poll(left).map_err(term)? {
                break;
            }
            let TermEvent::Key(key) = event::read().map_err(term)? else {
                continue;
            };
            if key.kind != KeyEventKind::Press {
                continue;
            }
            let KeyCode::Char(c) = key.code else {
                continue;
            };
            if c == 'c' && key.modifiers.contains(KeyModifiers::CONTROL) {
                return Ok(());
            }
            let n = model.status.as_ref().map_or(0, |(_, s)| s.name.len());
            match action_for(c, n) {
                Some(Action::Quit) => return Ok(()),
                Some(a) => act(a, &mut model, &mut link, Instant::now()),
                None => {}
            }
        }
    }
    Ok(())
}
