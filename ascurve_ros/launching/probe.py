"""
An rclpy node with its own Context that records topics and waits for conditions.

Used by ``ascurve demo`` and the process tests.  Messages are received on a background
executor thread; every wait is bounded and wakes on the arrival of a message, never on a sleep::

    with Probe(domain_id) as probe:
        plans = probe.subscribe(DiagnosticStatus, MOVE_PLAN, history=True)
        goal = probe.publisher(Float64, MOVE_GOAL)
        probe.wait_for_subscribers(goal, timeout=10)
        goal.publish(Float64(data=0.27))
        plans.wait_for_count(1, timeout=5)

Parameters of other nodes are set and read through their standard services
(:meth:`Probe.set_parameters`, :meth:`Probe.get_parameters`).
"""

import threading
import time
import warnings

from ascurve_ros.nodes.runtime import plan_qos, reliable_qos
import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.parameter import Parameter


class WaitTimeout(AssertionError):
    """A bounded wait ended before its condition held."""


class Recorder:
    """
    Messages received on one topic, in arrival order.

    Attributes
    ----------
    messages : list
        The received messages.
    arrivals : list of float
        ``time.monotonic()`` of each arrival.
    arrivals_ns : list of int
        ``time.time_ns()`` of each arrival at the callback (the clock of ROS stamps, for
        latency); this includes the wait for the probe's executor thread.
    received_ns : list of int
        The middleware's receive timestamp of each message (system clock, taken when the
        DDS layer received it, before any wait for the executor; 0 where the rmw gives none):
        the arrival time a subscriber in another process would see, without this process's
        scheduling.
    source_ns : list of int
        The publisher's source timestamp of each message (system clock, taken when it was
        published; 0 where the rmw gives none).

    """

    def __init__(self, probe, topic):
        self._probe = probe
        self.topic = topic
        self.messages = []
        self.arrivals = []
        self.arrivals_ns = []
        self.received_ns = []
        self.source_ns = []
        self.subscription = None

    def _callback(self, msg, info):
        # Two parameters: rclpy passes the message info (the rmw's timestamps) as well.
        with self._probe.cond:
            self.messages.append(msg)
            self.arrivals.append(time.monotonic())
            self.arrivals_ns.append(time.time_ns())
            self.received_ns.append(int(info.get('received_timestamp', 0)))
            self.source_ns.append(int(info.get('source_timestamp', 0)))
            self._probe.cond.notify_all()

    def snapshot(self):
        """Return a copy of the messages received so far."""
        with self._probe.cond:
            return list(self.messages)

    def clear(self):
        """Forget the messages received so far."""
        with self._probe.cond:
            self.messages.clear()
            self.arrivals.clear()
            self.arrivals_ns.clear()
            self.received_ns.clear()
            self.source_ns.clear()

    def wait_for_count(self, count, timeout):
        """
        Wait until at least ``count`` messages have arrived.

        Parameters
        ----------
        count : int
            Number of messages.
        timeout : float
            Seconds.

        Returns
        -------
        list
            The messages received (at least ``count``).

        """
        self._probe.wait_until(lambda: len(self.messages) >= count, timeout,
                               '%d message(s) on %s (got %d)'
                               % (count, self.topic, len(self.messages)))
        return self.snapshot()

    def wait_for(self, predicate, timeout, what=None):
        """
        Wait for a message satisfying ``predicate`` and return it.

        Parameters
        ----------
        predicate : callable
            ``predicate(msg) -> bool``.
        timeout : float
            Seconds.
        what : str, optional
            Description for the timeout message.

        Returns
        -------
        object
            The first matching message (searched from the oldest).

        """
        found = []

        def check():
            for msg in self.messages:
                if predicate(msg):
                    found.append(msg)
                    return True
            return False

        self._probe.wait_until(check, timeout, what or 'a matching message on %s' % self.topic)
        return found[0]


class Probe:
    """
    An rclpy node in ``domain_id`` with its own Context and executor thread.

    Parameters
    ----------
    domain_id : int
        ``ROS_DOMAIN_ID`` to join.
    name : str
        Node name.

    """

    def __init__(self, domain_id, name='ascurve_probe'):
        self.cond = threading.Condition()
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=int(domain_id),
                   signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
        self.node = rclpy.create_node(name, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._clients = {}
        self._closing = False
        self._thread = threading.Thread(target=self._spin, name='probe-executor', daemon=True)
        self._thread.start()

    def _spin(self):
        try:
            self.executor.spin()
        except (ExternalShutdownException, rclpy.executors.ShutdownException):
            pass
        except Exception:  # noqa: B902 - rcl's errors once the probe is being closed
            if not self._closing:
                raise

    def subscribe(self, msg_type, topic, depth=10000, history=False):
        """
        Record every message on ``topic`` (reliable QoS).

        Parameters
        ----------
        msg_type : type
            Message class.
        topic : str
            Topic name.
        depth : int
            History depth.
        history : bool
            Ask for transient-local durability: a publisher that keeps history
            (``move_plan``, ``vibration_report``) also delivers what it published before the
            two matched.  Discovery is not symmetric: :meth:`wait_for_publishers` sees the
            probe's side of the match, the node may match the probe later, and an answer it
            sends before then (a goal's plan) reaches only a subscription with history.

        Returns
        -------
        Recorder
            The recorder filling as messages arrive.

        """
        rec = Recorder(self, topic)
        qos = plan_qos(depth) if history else reliable_qos(depth)
        rec.subscription = self.node.create_subscription(msg_type, topic, rec._callback, qos)
        return rec

    def publisher(self, msg_type, topic, depth=100):
        """
        Create a reliable publisher.

        Parameters
        ----------
        msg_type : type
            Message class.
        topic : str
            Topic name.
        depth : int
            History depth.

        Returns
        -------
        rclpy.publisher.Publisher
            The publisher.

        """
        return self.node.create_publisher(msg_type, topic, reliable_qos(depth))

    def wait_until(self, predicate, timeout, what='condition'):
        """
        Wait until ``predicate()`` is true, re-checked on every received message.

        Parameters
        ----------
        predicate : callable
            Called with the probe's lock held.
        timeout : float
            Seconds.
        what : str or callable
            Description for the error (a callable is evaluated at the timeout).

        Raises
        ------
        WaitTimeout
            When the timeout passes first.

        """
        deadline = time.monotonic() + timeout
        with self.cond:
            while not predicate():
                left = deadline - time.monotonic()
                if left <= 0:
                    text = what() if callable(what) else what
                    raise WaitTimeout('timed out after %.1f s waiting for %s' % (timeout, text))
                # Graph changes (matching) do not notify; re-check at least every 50 ms.
                self.cond.wait(min(left, 0.05))

    def wait_for_subscribers(self, publisher, count=1, timeout=10.0):
        """
        Wait until ``publisher`` is matched with at least ``count`` subscriptions.

        Parameters
        ----------
        publisher : rclpy.publisher.Publisher
            The publisher.
        count : int
            Subscriptions required.
        timeout : float
            Seconds.

        """
        self.wait_until(lambda: publisher.get_subscription_count() >= count, timeout,
                        lambda: '%d subscriber(s) on %s (have %d)'
                        % (count, publisher.topic_name, publisher.get_subscription_count()))

    def wait_for_publishers(self, recorder, count=1, timeout=10.0):
        """
        Wait until the recorder's subscription is matched with ``count`` publishers.

        Parameters
        ----------
        recorder : Recorder
            From :meth:`subscribe`.
        count : int
            Publishers required.
        timeout : float
            Seconds.

        """
        sub = recorder.subscription
        self.wait_until(lambda: sub.get_publisher_count() >= count, timeout,
                        lambda: '%d publisher(s) on %s (have %d)'
                        % (count, recorder.topic, sub.get_publisher_count()))

    def wait_for_node(self, name, timeout=10.0):
        """
        Wait until a node called ``name`` is visible in the graph.

        Parameters
        ----------
        name : str
            Node name without namespace.
        timeout : float
            Seconds.

        """
        self.wait_until(lambda: name in self.node.get_node_names(), timeout,
                        lambda: 'node %r (seen %s)' % (name, self.node.get_node_names()))

    def _client(self, srv_type, service):
        """Return this probe's client of a service, created on first use and then kept."""
        key = (srv_type, service)
        if key not in self._clients:
            self._clients[key] = self.node.create_client(srv_type, service)
        return self._clients[key]

    def wait_for_service(self, srv_type, service, timeout=10.0):
        """
        Wait until this probe's client of a service is matched, ahead of a timed call.

        Discovery of a new client can take seconds on a loaded machine; a call whose moment
        matters (a stop while the stage cruises) is sent at once by a client made ready here.

        Parameters
        ----------
        srv_type : type
            Service class.
        service : str
            Service name.
        timeout : float
            Seconds.

        Returns
        -------
        rclpy.client.Client
            The ready client (kept for later calls).

        """
        client = self._client(srv_type, service)
        self.wait_until(client.service_is_ready, timeout, 'service %s' % service)
        return client

    def call(self, srv_type, service, request, timeout=10.0):
        """
        Call a service and return its response.

        The client is kept for later calls of the same service (:meth:`wait_for_service`), so
        only the first call waits for its discovery.

        Parameters
        ----------
        srv_type : type
            Service class.
        service : str
            Service name.
        request : object
            Request message.
        timeout : float
            Seconds for the service to appear plus the call.

        Returns
        -------
        object
            The response.

        """
        deadline = time.monotonic() + timeout
        # Sent once: a service need not be idempotent (a second ~/stop could stop the next
        # move).  Once the client is ready the request cannot be lost: with rmw_fastrtps
        # (Jazzy) "ready" means this client's request writer and response reader are both
        # matched, and the server holds a response until its writer has matched the
        # reader named in the request.
        client = self.wait_for_service(srv_type, service, timeout)
        future = client.call_async(request)

        def done(_):
            with self.cond:
                self.cond.notify_all()

        future.add_done_callback(done)
        try:
            self.wait_until(future.done, max(deadline - time.monotonic(), 0.0),
                            'the response of %s (sent once)' % service)
        except WaitTimeout:
            client.remove_pending_request(future)
            raise
        if future.exception() is not None:
            raise future.exception()
        return future.result()

    def set_parameters(self, node_name, values, timeout=10.0):
        """
        Set parameters of another node through its ``set_parameters`` service.

        Parameters
        ----------
        node_name : str
            Target node (relative names resolve in the probe's namespace).
        values : dict
            Parameter name to Python value (type inferred as rclpy does).
        timeout : float
            Seconds.

        Returns
        -------
        list of rcl_interfaces.msg.SetParametersResult
            One result per parameter, in the order given.

        """
        from rcl_interfaces.srv import SetParameters
        request = SetParameters.Request()
        request.parameters = [Parameter(k, value=v).to_parameter_msg()
                              for k, v in values.items()]
        return list(self.call(SetParameters, '%s/set_parameters' % node_name, request,
                              timeout).results)

    def get_parameters(self, node_name, names, timeout=10.0):
        """
        Read parameters of another node through its ``get_parameters`` service.

        Parameters
        ----------
        node_name : str
            Target node.
        names : list of str
            Parameter names.
        timeout : float
            Seconds.

        Returns
        -------
        dict
            Name to Python value.

        """
        from rcl_interfaces.srv import GetParameters
        from rclpy.parameter import parameter_value_to_python
        request = GetParameters.Request(names=list(names))
        response = self.call(GetParameters, '%s/get_parameters' % node_name, request, timeout)
        return {n: parameter_value_to_python(v) for n, v in zip(names, response.values)}

    def close(self):
        """
        Stop the executor thread, then destroy the node and shut the Context down (idempotent).

        The thread is joined before the node is destroyed: ``shutdown`` only asks the spin to
        end, and on a busy machine the thread was still in it when the node was destroyed,
        which raised ``InvalidHandle`` there.
        """
        self._closing = True
        if self.context.ok():
            self.executor.shutdown(timeout_sec=5.0)
            self._thread.join(timeout=5.0)
            if self._thread.is_alive():
                warnings.warn('the probe executor thread is still in a callback 5 s after '
                              'shutdown; destroying the node under it')
            self.node.destroy_node()
            rclpy.try_shutdown(context=self.context)
        self._thread.join(timeout=5.0)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
