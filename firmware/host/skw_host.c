/* The wearable played on a host: reads the link (a byte stream on stdin or a tty, or UDP
 * datagrams), decodes it with firmware/skate_wearable.c and prints each frame and what the
 * motor would do. Used by `skate-ros wearable-sim` and the tests. POSIX, not firmware.
 *
 *   skw_host stdin              COBS stream on standard input (e.g. a pty's master side)
 *   skw_host tty PATH BAUD      COBS stream from a serial port, set raw at BAUD
 *   skw_host udp PORT [ADDR]    one frame per datagram, bound to ADDR (default 0.0.0.0)
 *
 * Lines on stdout (one per event, flushed):
 *   frame seq=S level=L condition=C ttw_cs=T age_ms=A flags=F t_ns=REALTIME
 *   motor level=L pulses=P pulse_ms=M          on a level change
 *   drop status=N                              a packet thrown away (skate_wearable.h codes)
 *   silence ms=M motor level=3 pulses=1 pulse_ms=500   no valid frame for SKW_SILENCE_MS
 *   stats frames=... crc_errors=...            at the end (EOF, SIGINT or SIGTERM)
 */
#define _DEFAULT_SOURCE   /* cfmakeraw, with POSIX 2008 */
#include <arpa/inet.h>
#include <errno.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <poll.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/socket.h>
#include <termios.h>
#include <time.h>
#include <unistd.h>

#include "../skate_wearable.h"

static volatile sig_atomic_t stop_requested = 0;
static void on_signal(int sig) { (void)sig; stop_requested = 1; }

static long long now_ns(clockid_t clock)
{
    struct timespec ts;
    clock_gettime(clock, &ts);
    return (long long)ts.tv_sec * 1000000000LL + ts.tv_nsec;
}

static int last_level = -1;        /* what the motor last played (-1: nothing yet) */
static long long last_valid_ns;    /* monotonic */
static int silent = 0;

static void on_status(skw_decoder *d, int status, const skw_frame *f)
{
    if (status == SKW_FRAME) {
        printf("frame seq=%u level=%u condition=%u ttw_cs=%u age_ms=%u flags=%u t_ns=%lld\n",
               f->seq, f->level, f->condition, f->time_to_wobble_cs, f->age_ms, f->flags,
               now_ns(CLOCK_REALTIME));
        last_valid_ns = now_ns(CLOCK_MONOTONIC);
        silent = 0;
        if (f->level != last_level) {
            skw_pattern p = skw_buzz(f->level);
            printf("motor level=%u pulses=%u pulse_ms=%u\n", f->level, p.pulses, p.pulse_ms);
            last_level = f->level;
        }
    } else if (status < 0) {
        printf("drop status=%d\n", status);
    }
    (void)d;
}

static void check_silence(skw_decoder *d)
{
    long long quiet_ms = (now_ns(CLOCK_MONOTONIC) - last_valid_ns) / 1000000LL;
    if (!silent && quiet_ms > (long long)SKW_SILENCE_MS) {
        skw_pattern p = skw_buzz(SKW_STALE);
        silent = 1;
        last_level = SKW_STALE;   /* the next frame, whatever its level, is a change */
        skw_forget_sequence(d);
        printf("silence ms=%lld motor level=3 pulses=%u pulse_ms=%u\n", quiet_ms, p.pulses,
               p.pulse_ms);
    }
}

static speed_t baud_constant(long baud)
{
    switch (baud) {
    case 9600: return B9600;
    case 19200: return B19200;
    case 38400: return B38400;
    case 57600: return B57600;
    case 115200: return B115200;
    case 230400: return B230400;
#ifdef B460800
    case 460800: return B460800;
#endif
#ifdef B921600
    case 921600: return B921600;
#endif
    default: return 0;
    }
}

static int open_tty(const char *path, long baud)
{
    struct termios t;
    speed_t speed = baud_constant(baud);
    int fd;
    if (!speed) {
        fprintf(stderr, "skw_host: baud %ld is not a standard rate\n", baud);
        return -1;
    }
    fd = open(path, O_RDONLY | O_NOCTTY);
    if (fd < 0 || tcgetattr(fd, &t) != 0) {
        fprintf(stderr, "skw_host: %s: %s\n", path, strerror(errno));
        return -1;
    }
    cfmakeraw(&t);
    cfsetispeed(&t, speed);
    cfsetospeed(&t, speed);
    if (tcsetattr(fd, TCSANOW, &t) != 0) {
        fprintf(stderr, "skw_host: %s: baud %ld refused: %s\n", path, baud, strerror(errno));
        return -1;
    }
    return fd;
}

static int open_udp(long port, const char *addr)
{
    struct sockaddr_in sa;
    int one = 1;
    int fd = socket(AF_INET, SOCK_DGRAM, 0);
    if (fd < 0) {
        fprintf(stderr, "skw_host: socket: %s\n", strerror(errno));
        return -1;
    }
    memset(&sa, 0, sizeof sa);
    sa.sin_family = AF_INET;
    sa.sin_port = htons((uint16_t)port);
    if (inet_pton(AF_INET, addr, &sa.sin_addr) != 1) {
        fprintf(stderr, "skw_host: %s is not an IPv4 address\n", addr);
        return -1;
    }
    setsockopt(fd, SOL_SOCKET, SO_REUSEADDR, &one, sizeof one);
    if (bind(fd, (struct sockaddr *)&sa, sizeof sa) != 0) {
        fprintf(stderr, "skw_host: UDP %s:%ld: %s\n", addr, port, strerror(errno));
        return -1;
    }
    return fd;
}

int main(int argc, char **argv)
{
    skw_decoder d;
    skw_frame f;
    uint8_t buf[512];
    struct pollfd pfd;
    struct sigaction sa;
    int fd = -1, udp = 0;

    setvbuf(stdout, NULL, _IOLBF, 0);
    if (argc >= 2 && strcmp(argv[1], "stdin") == 0) {
        fd = 0;
    } else if (argc == 4 && strcmp(argv[1], "tty") == 0) {
        fd = open_tty(argv[2], strtol(argv[3], NULL, 10));
    } else if ((argc == 3 || argc == 4) && strcmp(argv[1], "udp") == 0) {
        fd = open_udp(strtol(argv[2], NULL, 10), argc == 4 ? argv[3] : "0.0.0.0");
        udp = 1;
    } else {
        fprintf(stderr, "usage: skw_host stdin | tty PATH BAUD | udp PORT [ADDR]\n");
        return 2;
    }
    if (fd < 0)
        return 1;
    memset(&sa, 0, sizeof sa);
    sa.sa_handler = on_signal;
    sigaction(SIGINT, &sa, NULL);
    sigaction(SIGTERM, &sa, NULL);
    skw_init(&d);
    last_valid_ns = now_ns(CLOCK_MONOTONIC);
    if (udp) {
        struct sockaddr_in local;
        socklen_t n = sizeof local;
        getsockname(fd, (struct sockaddr *)&local, &n);
        printf("listening udp port=%u\n", ntohs(local.sin_port));
    }
    pfd.fd = fd;
    pfd.events = POLLIN;
    while (!stop_requested) {
        int ready = poll(&pfd, 1, 20);
        ssize_t got, i;
        if (ready < 0) {
            if (errno == EINTR)
                continue;
            break;
        }
        check_silence(&d);
        if (ready == 0)
            continue;
        got = read(fd, buf, sizeof buf);
        if (got < 0 && (errno == EINTR || errno == EAGAIN))
            continue;
        if (got <= 0)
            break;                         /* EOF, or the pty's other side closed (EIO) */
        if (udp) {
            on_status(&d, skw_datagram(&d, buf, (uint32_t)got, &f), &f);
        } else {
            for (i = 0; i < got; ++i)
                on_status(&d, skw_feed(&d, buf[i], &f), &f);
        }
    }
    printf("stats frames=%lu cobs_errors=%lu length_errors=%lu crc_errors=%lu magic_errors=%lu "
           "version_errors=%lu field_errors=%lu old_frames=%lu\n",
           (unsigned long)d.frames, (unsigned long)d.cobs_errors,
           (unsigned long)d.length_errors, (unsigned long)d.crc_errors,
           (unsigned long)d.magic_errors, (unsigned long)d.version_errors,
           (unsigned long)d.field_errors, (unsigned long)d.old_frames);
    return 0;
}
