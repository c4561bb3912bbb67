// skate_ros wearable: drives a vibration motor from the wearable_link's frames.
//
// Serial (USB CDC, as ESP32, Arduino and nRF52 boards present it) by default: the link's
// `serial.port` is this board's port, `serial.baud` SKW_BAUD. On an ESP32 with SKW_WIFI set
// to 1 it listens on UDP port SKW_UDP_PORT instead (the link's transport: udp).
//
// The patterns are wearable_example's (skw_buzz in skate_wearable.c): OK none, WARN 1 x 80 ms,
// ERROR 3 x 50 ms, STALE 1 x 500 ms. No valid frame for SKW_SILENCE_MS (500 ms) is "no
// protection" too: the same long pulse, never OK. Copy skate_wearable.h and skate_wearable.c
// beside this file before building (docs/WEARABLE.md, "Flashing the example").
#include "skate_wearable.h"

#ifndef SKW_WIFI
#define SKW_WIFI 0
#endif
#define MOTOR_PIN 5            // to the motor driver's input (a transistor or a DRV2605 IN)
#define SKW_BAUD 115200
#define SKW_UDP_PORT 5790
#define GAP_MS 80              // between the pulses of one pattern

#if SKW_WIFI
#include <WiFi.h>
#include <WiFiUdp.h>
const char *WIFI_SSID = "skate-lab";      // your network
const char *WIFI_PASSWORD = "change-me";
WiFiUDP udp;
#endif

static skw_decoder decoder;
static int motor_level = -1;          // the level the motor last played (-1: none yet)
static unsigned long last_valid_ms;
static bool silent = false;

// the pattern being played, without blocking the decoder
static uint8_t pulses_left = 0;
static uint16_t pulse_ms = 0;
static bool motor_on = false;
static unsigned long phase_since = 0;

static void play(uint8_t level)
{
    skw_pattern p = skw_buzz(level);
    pulses_left = p.pulses;
    pulse_ms = p.pulse_ms;
    motor_on = false;
    phase_since = millis() - GAP_MS;    // the first pulse starts now
    motor_level = level;
}

static void run_motor(void)
{
    unsigned long now = millis();
    if (motor_on && now - phase_since >= pulse_ms) {
        digitalWrite(MOTOR_PIN, LOW);
        motor_on = false;
        phase_since = now;
    } else if (!motor_on && pulses_left > 0 && now - phase_since >= GAP_MS) {
        digitalWrite(MOTOR_PIN, HIGH);
        motor_on = true;
        pulses_left--;
        phase_since = now;
    }
}

static void on_frame(const skw_frame *f)
{
    last_valid_ms = millis();
    silent = false;
    if (f->level != motor_level)       // act at once on every change
        play(f->level);
}

void setup()
{
    pinMode(MOTOR_PIN, OUTPUT);
    digitalWrite(MOTOR_PIN, LOW);
    skw_init(&decoder);
#if SKW_WIFI
    WiFi.begin(WIFI_SSID, WIFI_PASSWORD);
    while (WiFi.status() != WL_CONNECTED)
        delay(100);
    udp.begin(SKW_UDP_PORT);
#else
    Serial.begin(SKW_BAUD);
#endif
    last_valid_ms = millis();
}

void loop()
{
    skw_frame f;
#if SKW_WIFI
    uint8_t datagram[32];
    int n = udp.parsePacket();
    if (n > 0) {
        n = udp.read(datagram, sizeof datagram);
        if (skw_datagram(&decoder, datagram, (uint32_t)n, &f) == SKW_FRAME)
            on_frame(&f);
    }
#else
    while (Serial.available() > 0) {
        if (skw_feed(&decoder, (uint8_t)Serial.read(), &f) == SKW_FRAME)
            on_frame(&f);
    }
#endif
    if (!silent && millis() - last_valid_ms > SKW_SILENCE_MS) {
        silent = true;                  // the monitor or the link is gone: no protection
        skw_forget_sequence(&decoder);  // a restarted link is taken whatever its numbers
        play(SKW_STALE);
    }
    run_motor();
}
