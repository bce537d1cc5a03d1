/* The cost of the system calls on hpsd's receive-and-answer path, in the
 * kernel it runs on: what hil/bench-vm.sh sets beside the reaction times.
 *
 *   hps-syscalls [IFACE]
 *
 * Prints `name ns` lines, each the median over 2000 runs of one call (or
 * one round trip), on CLOCK_MONOTONIC:
 *   clock_gettime      CLOCK_MONOTONIC (the vDSO: no system call)
 *   getppid            the bare system call
 *   nanosleep_past     clock_nanosleep(TIMER_ABSTIME) to a time passed
 * and with IFACE (a CAN interface, e.g. vcan0; skipped if it cannot be
 * opened):
 *   recvmsg_empty      recvmsg(MSG_DONTWAIT) on an empty raw CAN socket
 *                      with SO_TIMESTAMPNS: EAGAIN
 *   recvmmsg_empty     recvmmsg of up to 8 frames, likewise
 *   ppoll_empty        ppoll with a zero timeout on it
 *   write              write(2) of a classic frame (delivered to one
 *                      other socket)
 *   write_recvmsg      that write and the recvmsg of the frame on the
 *                      other socket, with its timestamp
 *   write_recvmmsg     the same with recvmmsg (one frame of up to 8)
 * and round trips: this process (SCHED_FIFO 49 if it may) writes a frame,
 * a child (SCHED_FIFO 50, which wakes at once, as hpsd over the plant)
 * answers it, this process reads the answer (blocking read):
 *   rtt_read           the child: blocking read, write (the reflector)
 *   rtt_ppoll          the child: ppoll with a timeout, recvmmsg, write
 *                      (hpsd's sensor-triggered wait)
 *   rtt_ppoll_eagain   the child: ppoll, recvmsg, recvmsg (EAGAIN),
 *                      clock_nanosleep to a passed time, recvmsg
 *                      (EAGAIN), write (hpsd's before recvmmsg)
 */
#define _GNU_SOURCE
#include <errno.h>
#include <linux/can.h>
#include <linux/can/raw.h>
#include <net/if.h>
#include <poll.h>
#include <sched.h>
#include <signal.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/ioctl.h>
#include <sys/mman.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#define RUNS 2000
#define PING 0x7F2
#define PONG 0x7F3

static int64_t now_ns(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (int64_t)t.tv_sec * 1000000000 + t.tv_nsec;
}

static int cmp(const void *a, const void *b)
{
    int64_t x = *(const int64_t *)a, y = *(const int64_t *)b;
    return (x > y) - (x < y);
}

static int64_t runs[RUNS];

static void report(const char *name)
{
    qsort(runs, RUNS, sizeof runs[0], cmp);
    printf("%s %lld\n", name, (long long)runs[RUNS / 2]);
    fflush(stdout);
}

/* A raw CAN socket on iface that receives only `rx_id` (or nothing, 0),
 * non-blocking if asked, with SO_TIMESTAMPNS; -1 if it cannot be opened. */
static int can_socket(const char *iface, canid_t rx_id, int nonblock)
{
    int s = socket(PF_CAN, SOCK_RAW | (nonblock ? SOCK_NONBLOCK : 0), CAN_RAW);
    if (s < 0)
        return -1;
    struct ifreq ifr;
    memset(&ifr, 0, sizeof ifr);
    strncpy(ifr.ifr_name, iface, IFNAMSIZ - 1);
    if (ioctl(s, SIOCGIFINDEX, &ifr) < 0) {
        close(s);
        return -1;
    }
    struct can_filter f = { .can_id = rx_id, .can_mask = CAN_SFF_MASK | CAN_EFF_FLAG | CAN_RTR_FLAG };
    int one = 1;
    if (setsockopt(s, SOL_CAN_RAW, CAN_RAW_FILTER, rx_id ? &f : NULL, rx_id ? sizeof f : 0) < 0 ||
        setsockopt(s, SOL_SOCKET, SO_TIMESTAMPNS, &one, sizeof one) < 0) {
        close(s);
        return -1;
    }
    struct sockaddr_can addr = { .can_family = AF_CAN, .can_ifindex = ifr.ifr_ifindex };
    if (bind(s, (struct sockaddr *)&addr, sizeof addr) < 0) {
        close(s);
        return -1;
    }
    return s;
}

static struct can_frame frame_buf[8];
static char ctrl_buf[8][64] __attribute__((aligned(8)));

static ssize_t recv_one(int s, int flags)
{
    struct iovec iov = { .iov_base = &frame_buf[0], .iov_len = sizeof frame_buf[0] };
    struct msghdr m = { .msg_iov = &iov, .msg_iovlen = 1, .msg_control = ctrl_buf[0], .msg_controllen = sizeof ctrl_buf[0] };
    return recvmsg(s, &m, flags);
}

static int recv_batch(int s)
{
    struct iovec iov[8];
    struct mmsghdr h[8];
    memset(h, 0, sizeof h);
    for (int i = 0; i < 8; i++) {
        iov[i].iov_base = &frame_buf[i];
        iov[i].iov_len = sizeof frame_buf[i];
        h[i].msg_hdr.msg_iov = &iov[i];
        h[i].msg_hdr.msg_iovlen = 1;
        h[i].msg_hdr.msg_control = ctrl_buf[i];
        h[i].msg_hdr.msg_controllen = sizeof ctrl_buf[i];
    }
    return recvmmsg(s, h, 8, MSG_DONTWAIT, NULL);
}

static void send_id(int s, canid_t id)
{
    struct can_frame f;
    memset(&f, 0, sizeof f);
    f.can_id = id;
    f.len = 8;
    if (write(s, &f, sizeof f) < 0 && errno != ENOBUFS) {
        perror("syscalls: write");
        exit(1);
    }
}

static void fifo(int prio)
{
    struct sched_param sp = { .sched_priority = prio };
    sched_setscheduler(0, SCHED_FIFO, &sp);
}

/* The answering child of a round trip, in `mode` (0 read, 1 ppoll +
 * recvmmsg, 2 ppoll + recvmsg + EAGAIN + nanosleep + EAGAIN). */
static void answer(const char *iface, int mode)
{
    fifo(50);
    int s = can_socket(iface, PING, mode != 0);
    if (s < 0)
        exit(1);
    struct timespec past = { 0, 0 };
    for (;;) {
        if (mode == 0) {
            if (read(s, &frame_buf[0], sizeof frame_buf[0]) < 0)
                continue;
        } else {
            struct pollfd p = { .fd = s, .events = POLLIN };
            struct timespec t = { 1, 0 };
            if (ppoll(&p, 1, &t, NULL) <= 0)
                continue;
            if (mode == 1) {
                if (recv_batch(s) <= 0)
                    continue;
            } else {
                if (recv_one(s, MSG_DONTWAIT) < 0)
                    continue;
                recv_one(s, MSG_DONTWAIT);
                clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &past, NULL);
                recv_one(s, MSG_DONTWAIT);
            }
        }
        send_id(s, PONG);
    }
}

static void round_trip(const char *iface, int mode, const char *name)
{
    int s = can_socket(iface, PONG, 0);
    if (s < 0)
        return;
    pid_t child = fork();
    if (child == 0)
        answer(iface, mode);
    usleep(100000);
    for (int i = 0; i < RUNS; i++) {
        int64_t t0 = now_ns();
        send_id(s, PING);
        if (read(s, &frame_buf[0], sizeof frame_buf[0]) < 0) {
            perror("syscalls: read");
            exit(1);
        }
        runs[i] = now_ns() - t0;
    }
    kill(child, SIGKILL);
    waitpid(child, NULL, 0);
    close(s);
    report(name);
}

int main(int argc, char **argv)
{
    if (argc > 2) {
        fprintf(stderr, "usage: %s [IFACE]\n", argv[0]);
        return 2;
    }
    mlockall(MCL_CURRENT | MCL_FUTURE);
    fifo(49);
    struct timespec past = { 0, 0 }, t;
    for (int i = 0; i < RUNS; i++) {
        int64_t t0 = now_ns();
        clock_gettime(CLOCK_MONOTONIC, &t);
        int64_t t1 = now_ns();
        clock_gettime(CLOCK_MONOTONIC, &t);
        clock_gettime(CLOCK_MONOTONIC, &t);
        runs[i] = now_ns() - t1 - (t1 - t0);
    }
    report("clock_gettime");
    for (int i = 0; i < RUNS; i++) {
        int64_t t0 = now_ns();
        getppid();
        runs[i] = now_ns() - t0;
    }
    report("getppid");
    for (int i = 0; i < RUNS; i++) {
        int64_t t0 = now_ns();
        clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &past, NULL);
        runs[i] = now_ns() - t0;
    }
    report("nanosleep_past");
    if (argc < 2)
        return 0;
    const char *iface = argv[1];
    int rx = can_socket(iface, PING, 1), tx = can_socket(iface, 0, 1);
    if (rx < 0 || tx < 0) {
        fprintf(stderr, "syscalls: cannot open %s; CAN figures skipped\n", iface);
        return 0;
    }
    for (int i = 0; i < RUNS; i++) {
        int64_t t0 = now_ns();
        recv_one(rx, MSG_DONTWAIT);
        runs[i] = now_ns() - t0;
    }
    report("recvmsg_empty");
    for (int i = 0; i < RUNS; i++) {
        int64_t t0 = now_ns();
        recv_batch(rx);
        runs[i] = now_ns() - t0;
    }
    report("recvmmsg_empty");
    for (int i = 0; i < RUNS; i++) {
        struct pollfd p = { .fd = rx, .events = POLLIN };
        struct timespec zero = { 0, 0 };
        int64_t t0 = now_ns();
        ppoll(&p, 1, &zero, NULL);
        runs[i] = now_ns() - t0;
    }
    report("ppoll_empty");
    for (int i = 0; i < RUNS; i++) {
        int64_t t0 = now_ns();
        send_id(tx, PING);
        runs[i] = now_ns() - t0;
        recv_one(rx, MSG_DONTWAIT);
    }
    report("write");
    for (int i = 0; i < RUNS; i++) {
        int64_t t0 = now_ns();
        send_id(tx, PING);
        recv_one(rx, MSG_DONTWAIT);
        runs[i] = now_ns() - t0;
    }
    report("write_recvmsg");
    for (int i = 0; i < RUNS; i++) {
        int64_t t0 = now_ns();
        send_id(tx, PING);
        recv_batch(rx);
        runs[i] = now_ns() - t0;
    }
    report("write_recvmmsg");
    close(rx);
    close(tx);
    round_trip(iface, 0, "rtt_read");
    round_trip(iface, 1, "rtt_ppoll");
    round_trip(iface, 2, "rtt_ppoll_eagain");
    return 0;
}
